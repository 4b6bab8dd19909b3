"""
`make bench`: every benchmark under bench/, one table of ratios, and bench/results.json.

Each benchmark runs in its own process, one after the other (so that none shares the
machine with another), with --json; its docstring states its method (warm-up, repetitions,
median). Every row of the table is a ratio of two figures measured side by side in that
benchmark's run on this machine:
  projection   cvxpy us/call / ours (cached Projector; fresh project(); both with the
               'auto' solver; and a cached Projector with OSQP), the product's (fisher)
               family, n = 2, 12, 24, cvxpy with OSQP (its default) and CLARABEL; targets
               50x at n <= 12, 25x at n = 24 (none for the OSQP row)
  learner      simulator cost per step / learner cost per step, per task (in-process;
               targets: learner at most 1.25x the simulator (uBot), 0.75x (arm))
  in-process   steps/s of the whole training loop / the target (uBot 40,000, arm 20,000)
  lock-step    graph steps/s / raw rclpy ping-pong round trips/s, medians of 5 interleaved
               repeats (targets 0.35 one process, 0.65 three processes)
  real time    simulated seconds / wall seconds in lock-step through the graph, per task
  bag          our bag writer's us/message / the raw mcap writer's
  peer         SafeOpt's learner time per episode / PNAC's (uBot, same run)
  latency      real time, 100 and 500 Hz, in interleaved blocks: the raw echo node's p99
               state-to-answer latency / the controller's (target 1 / 1.5 at 500 Hz), the
               missed control periods (echo + 1) / (controller + 1) (target 0.5 at
               500 Hz) and 1 / (1 + missed) (target 1 at 100 Hz)
  executors    the local process pool's wall time / Ray's for 8 arm trials, on a running
               Ray instance (target 1/1.3) and with the instance's start and stop
bench/soak.py is a soak (hours), not part of `make bench`; nor is the arm's peer
comparison, python bench/bench_peer.py --task arm (estimated 6-8 minutes on 2 cores).
The results (rows and every benchmark's full JSON, with the commit, version and machine) go
to --out (bench/results.json for a full run, bench/results.partial.json for --quick or
--only; the peer comparison's records and plot beside it, in <name>_peer/), rewritten
after each benchmark; a file already there is first moved to <name>.previous.json and its
ratios are shown beside the new ones, for comparison across versions. A benchmark that
fails is reported and the others still run; the exit code is then 1.
Usage: python bench/run_all.py [--only projection,inprocess,ros,bag,peer,latency,executors]
       [--quick]
       [--out bench/results.json]
"""

import argparse
import datetime
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / 'bench'
sys.path.insert(0, str(BENCH))

from peer import report as peer_report  # noqa: E402

# name: (script, full-size arguments, --quick arguments)
BENCHMARKS = {
    'projection': ('bench_projection.py', [], ['--repeats', '1', '--qps', '3']),
    'inprocess': ('bench_inprocess.py', [], ['--episodes-scale', '0.2']),
    'ros': ('bench_ros.py', ['--episodes', '3', '--repeat', '5'],
            ['--episodes', '1', '--repeat', '1', '--round-trips', '1000']),
    'bag': ('bench_bag.py', [], ['--steps', '2000', '--repeat', '1']),
    'peer': ('bench_peer.py', [], ['--seeds', '1', '--episodes', '6', '--eval-episodes', '1',
                                   '--methods', 'pnac,safeopt']),
    'latency': ('bench_latency.py', [], ['--steps', '300', '--blocks', '2']),
    'executors': ('bench_executors.py', [], ['--trials', '2', '--episodes', '2']),
}


def run_benchmark(name, quick, extra=(), python=sys.executable):
    """Run one benchmark with --json; return (its JSON, seconds). Raise on failure."""
    script, full, small = BENCHMARKS[name]
    start = time.perf_counter()
    done = subprocess.run([python, str(BENCH / script), '--json'] + (small if quick else full)
                          + list(extra), capture_output=True, text=True, cwd=ROOT)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f'bench/{script} exited {done.returncode}:\n{done.stderr[-3000:]}')
    return parse_json(done.stdout, f'bench/{script}'), seconds


def parse_json(text, source):
    """
    Return the first JSON object or array that starts a line of `text`.

    Lines before it (pybullet prints one on import, ROS may log to stdout) and text after it
    are skipped.
    """
    decoder, offset = json.JSONDecoder(), 0
    for line in text.splitlines(keepends=True):
        if line[:1] in '{[':
            try:
                return decoder.raw_decode(text, offset)[0]
            except json.JSONDecodeError:
                pass
        offset += len(line)
    raise RuntimeError(f'{source} printed no JSON:\n{text[-3000:]}')


def _row(group, name, ours, reference, ratio, unit, target=None):
    return {'group': group, 'name': name, 'ours': ours, 'reference': reference,
            'ratio': ratio, 'unit': unit, 'target': target,
            'met': None if target is None else bool(ratio >= target)}


def rows_of(name, data):
    """Return the table rows of one benchmark's JSON."""
    if name == 'projection':
        return [_row('projection', f'n={r["n"]} {r["ours"]} ({r["solver"]}) vs '
                     f'{r["cvxpy"][6:]}', r['ours_stats']['us_per_call'],
                     r['cvxpy_stats']['us_per_call'], r['ratio'], 'cvxpy us / ours us',
                     None if 'osqp' in r['ours'] else 50.0 if r['n'] <= 12 else 25.0)
                for r in data['results'] if r['family'] == 'fisher']
    if name == 'inprocess':
        out = []
        for r in data:
            limit = {'ubot': 1.25, 'arm': 0.75}.get(r['task'])
            out.append(_row('learner', f'{r["task"]} sim / learner cost per step '
                            f'(learner/sim {r["learner_over_sim"]:.2f}, target <= {limit})',
                            None, None, 1.0 / r['learner_over_sim'], 'cost ratio',
                            None if limit is None else 1.0 / limit))
            out.append(_row('in-process', f'{r["task"]} steps/s', r['steps_per_second'],
                            r['target'], r['steps_per_second'] / r['target'],
                            'steps/s / target', 1.0))
        return out
    if name == 'ros':
        out = [_row('lock-step', f'{label} graph / ping-pong', data[label]['graph_steps_per_s'],
                    data[label]['ceiling_round_trips_per_s'], data[label]['ratio'],
                    'steps/s / round trips/s', target)
               for label, target in (('one process', 0.35), ('multi-process', 0.65))]
        for task, rtf in data['real_time_factor_multi_process'].items():
            out.append(_row('real time', f'{task} lock-step, 3 processes', None, None, rtf,
                            'sim s / wall s'))
        return out
    if name == 'bag':
        us = data['us_per_message']
        return [_row('bag', 'writer / raw mcap writer', us['writer'], us['raw mcap'],
                     data['writer_vs_raw'], 'our us / raw us')]
    if name == 'peer':
        by = {r['method']: r for r in data['rows']}
        if 'pnac' in by and 'safeopt' in by:
            ours, theirs = by['pnac']['learner_ms_per_episode'], by['safeopt'][
                'learner_ms_per_episode']
            return [_row('peer', 'SafeOpt / PNAC learner time per episode', ours, theirs,
                         theirs / ours, 'ms / ms')]
        return []
    if name == 'latency':
        out = []
        for r in data:
            rate, g, e = r['rate_hz'], r['graph'], r['echo']
            blocks = f'{r.get("blocks", 1)} interleaved blocks'
            out.append(_row('latency', f'{rate:g} Hz echo p99 / controller p99 '
                            f'({e["p99_ms"]:.2f} / {g["p99_ms"]:.2f} ms, {blocks})',
                            g['p99_ms'], e['p99_ms'], e['p99_ms'] / g['p99_ms'], 'ms / ms',
                            1 / 1.5 if rate >= 500 else None))
            out.append(_row('latency', f'{rate:g} Hz: (echo missed + 1) / (controller '
                            f'missed + 1), {g["missed_periods"]} of {g["answered"]} ('
                            f'{g.get("missed_after_a_late_state", "?")} after a late state, '
                            f'{g.get("answers_slower_than_a_period", "?")} answers slower '
                            f'than a period; echo {e["missed_periods"]}; '
                            f'{g.get("scheduling", "?")})', g['missed_periods'],
                            e['missed_periods'], (e['missed_periods'] + 1)
                            / (g['missed_periods'] + 1), 'missed / missed',
                            0.5 if rate >= 500 else None))
            out.append(_row('latency', f'{rate:g} Hz: 1 / (1 + missed periods)',
                            g['missed_periods'], None, 1.0 / (1 + g['missed_periods']),
                            '1 = none missed', 1.0 if rate <= 100 else None))
        return out
    if name == 'executors':
        equal = f'records equal: {data["equal_records"]}'
        return [_row('executors', f'local / Ray, running ({equal})',
                     data['local_seconds'], data['ray_running_seconds'],
                     1.0 / data['ray_running_over_local'], 's / s', 1 / 1.3),
                _row('executors', f'local / Ray, its start+stop '
                     f'({data["ray_start_stop_seconds"]:.1f} s)', data['local_seconds'],
                     data['ray_seconds'], 1.0 / data['ray_over_local'], 's / s')]
    raise KeyError(name)


def table(rows, previous):
    """Format the rows (and the previous run's ratios, where known) as a text table."""
    old = {(r['group'], r['name']): r['ratio'] for r in previous}
    head = (f'{"group":<11}{"row":<44}{"ratio":>9}{"target":>8}  {"":<7}{"previous":>9}  '
            f'{"unit"}')
    lines = [head, '-' * len(head)]
    for r in rows:
        target = '' if r['target'] is None else f'{r["target"]:.3g}'
        met = '' if r['met'] is None else ('met' if r['met'] else 'NOT met')
        prev = old.get((r['group'], r['name']))
        prev = '' if prev is None else f'{prev:.3g}'
        lines.append(f'{r["group"]:<11}{r["name"]:<44}{r["ratio"]:>9.3g}{target:>8}  '
                     f'{met:<7}{prev:>9}  {r["unit"]}')
    return '\n'.join(lines)


def _commit():
    try:
        return subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True, text=True,
                              cwd=ROOT, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def main(argv=None):
    """Run the benchmarks, print the table, write the results file; 0 if all ran."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--only', default=','.join(BENCHMARKS))
    parser.add_argument('--quick', action='store_true',
                        help='tiny sizes (checks that everything runs; figures meaningless)')
    parser.add_argument('--out', help='results file (default bench/results.json; for --quick '
                        'or --only runs bench/results.partial.json)')
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.only.split(',') if n.strip()]
    unknown = sorted(set(names) - set(BENCHMARKS))
    if unknown:
        parser.error(f'--only: unknown benchmarks {unknown} (known: {", ".join(BENCHMARKS)})')
    partial = args.quick or set(names) != set(BENCHMARKS)
    out = Path(args.out or BENCH / ('results.partial.json' if partial else 'results.json'))
    out.parent.mkdir(parents=True, exist_ok=True)
    previous = _previous_rows(out)
    sys.path.insert(0, str(ROOT))
    import pnac_ros
    result = {'version': getattr(pnac_ros, '__version__', None), 'commit': _commit(),
              'date': datetime.datetime.now(datetime.timezone.utc).isoformat(),
              'machine': {'python': platform.python_version(), 'cpus': os.cpu_count(),
                          'machine': platform.machine(), 'platform': platform.platform()},
              'quick': args.quick, 'seconds': {}, 'rows': [], 'benchmarks': {}, 'failed': {}}
    if out.exists():                        # kept once, for comparison
        out.replace(out.with_name(out.stem + '.previous' + out.suffix))
    for name in names:
        print(f'running bench/{BENCHMARKS[name][0]} ...', flush=True)
        extra = ['--out', str(out.with_name(out.stem + '_peer'))] if name == 'peer' else []
        try:
            data, result['seconds'][name] = run_benchmark(name, args.quick, extra)
            result['rows'].extend(rows_of(name, data))
            result['benchmarks'][name] = data
        except (RuntimeError, KeyError, TypeError, ValueError) as exc:
            result['failed'][name] = str(exc)
            print(f'bench/{BENCHMARKS[name][0]} FAILED: {exc}', file=sys.stderr)
        out.write_text(json.dumps(result, indent=1) + '\n')    # after each benchmark
    print(table(result['rows'], previous))
    if 'peer' in result['benchmarks']:
        peer = result['benchmarks']['peer']
        print('\npeer comparison (uBot, bench/bench_peer.py):')
        print(peer_report.table(peer['best'], peer['rows'],
                                peer.get('window', peer_report.WINDOW)))
    seconds = result['seconds']
    print(f'{sum(seconds.values()):.0f} s in all ('
          + ', '.join(f'{n} {s:.0f} s' for n, s in seconds.items()) + f'); wrote {out}')
    if result['failed']:
        print(f'FAILED: {", ".join(result["failed"])}', file=sys.stderr)
        return 1
    return 0


def _previous_rows(path):
    """Return the rows of an earlier results file, or [] (with a warning if unreadable)."""
    if not path.exists():
        return []
    try:
        return list(json.loads(path.read_text())['rows'])
    except (ValueError, KeyError, TypeError) as exc:
        print(f'{path}: not a results file ({exc}); no previous figures shown',
              file=sys.stderr)
        return []


if __name__ == '__main__':
    sys.exit(main())
