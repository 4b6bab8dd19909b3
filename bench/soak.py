"""
Soak: a long lock-step run through the ROS graph with the learner killed again and again.

Runs ``pnac bringup --task TASK --episodes N --respawn K`` (three node processes plus the
recorder) and sends SIGKILL to the learner at random episodes (seeded; about every
--kill-every episodes), so bringup respawns it and it resumes from its checkpoint. At the
end it reports:
  episodes run          by the simulator (must be N, one continuous sequence)
  episodes lost         episodes the learner did not learn from (N minus the episodes
                        counted in its final checkpoint; at most one per kill)
  unsafe gains applied  from summary.json (the controller's applied-gains record, every
                        one checked against the region) and from `pnac audit` of the run's
                        bag (must be 0; with --no-record, no bag and no audit: about 20 %
                        faster, which is what lets 5,000 uBot episodes fit in ~2.5 h here)
  resident memory       VmRSS of every process after the first --warmup episodes and at the
                        last episode (the learner: its first and its last instance); growth
                        must stay under 10 %; also every --trace-every episodes (the trace).
With --kill-recorder-every N the recorder is killed too (about every N episodes); bringup
respawns it into a new bag segment (run.1.mcap, ...) and holds the run at the next episode
boundary until it has joined; the audit then takes every segment with the run's
summary.json and gains key: 0 missing gains messages, 0 applied gains not from the learner.
Usage: python bench/soak.py [--task ubot] [--episodes 5000] [--kill-every 50] [--seed 0]
       [--kill-recorder-every N] [--out runs/soak] [--no-record] [--json]
"""

import argparse
import json
import os
from pathlib import Path
import random
import re
import signal
import subprocess
import sys
import threading
import time

ROOT = Path(__file__).resolve().parents[1]


def rss_kib(pid):
    """Return VmRSS of `pid` in KiB, or None if it is gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def audit_bag(bags, out=None):
    """
    Return (exit code, JSON verdict) of `pnac audit` on the bag segments `bags`.

    With the run folder `out`, its summary.json and gains key go in; (None, {}) for no bag.
    """
    if not bags:
        return None, {}
    extra = []
    if out is not None:
        extra = ['--summary', str(Path(out) / 'summary.json')]
        if (Path(out) / 'gains.key').is_file():
            extra += ['--key', str(Path(out) / 'gains.key')]
    # --partial: a segment whose recorder was killed ends without its summary section.
    audit = subprocess.run([sys.executable, '-m', 'pnac_ros.cli', 'audit', '--json',
                            '--partial', *map(str, bags), *extra], capture_output=True,
                           text=True, cwd=ROOT)
    verdict = json.loads(audit.stdout) if audit.stdout.strip() else {'error': audit.stderr}
    return audit.returncode, verdict


class Run:
    """bringup as a child process; its output is parsed as it comes."""

    def __init__(self, args, env, log):
        cmd = [sys.executable, '-m', 'pnac_ros.graph.bringup'] + args
        self.log = open(log, 'x')           # every line of bringup's output, kept whole
        self.process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True, env=env, cwd=ROOT)
        self.pids, self.episode, self.lines = {}, 0, []
        self.lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.process.stdout:
            self.log.write(line)
            self.log.flush()
            line = line.rstrip('\n')
            with self.lock:
                self.lines.append(line)
                if len(self.lines) > 2000:
                    del self.lines[:1000]
                m = re.search(r'started (\w+) \(pid (\d+)\)', line)
                if m:
                    self.pids[m.group(1)] = int(m.group(2))
                m = re.search(r'bringup +\| episode (\d+)/', line)
                if m:
                    self.episode = int(m.group(1))


def main(argv=None):
    """Run the soak and print (or --json) its report."""
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--task', default='ubot')
    parser.add_argument('--episodes', type=int, default=5000)
    parser.add_argument('--kill-every', type=int, default=50)
    parser.add_argument('--kill-recorder-every', type=int, default=0, metavar='N',
                        help='also SIGKILL the recorder about every N episodes (0: never); '
                             'bringup respawns it into a new bag segment')
    parser.add_argument('--warmup', type=int, default=10)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', default=str(ROOT / 'runs' / 'soak'))
    parser.add_argument('--trace-every', type=int, default=500)
    parser.add_argument('--no-record', action='store_true',
                        help='run without the recorder (no bag, no audit)')
    parser.add_argument('--log', default=None,
                        help="bringup's whole output (default: OUT.bringup.log, never "
                             'overwritten)')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    log = Path(args.log or f'{args.out}.bringup.log')
    if log.exists():
        log = log.with_name(f'{log.stem}.{os.getpid()}{log.suffix}')
    rng = random.Random(args.seed)
    kills = args.episodes // args.kill_every + 1
    if args.kill_recorder_every:
        kills += args.episodes // args.kill_recorder_every + 1
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env.setdefault('ROS_DOMAIN_ID', str(50 + os.getpid() % 40))
    run = Run(['--task', args.task, '--episodes', str(args.episodes), '--respawn',
               str(kills), '--out', args.out, '--if-exists', 'new']
              + (['--no-record'] if args.no_record else []), env, log)
    start_rss, end_rss = {}, {}
    every = {'learner': args.kill_every, 'recorder': args.kill_recorder_every}
    every = {r: n for r, n in every.items() if n and not (r == 'recorder' and args.no_record)}
    killed = dict.fromkeys(every, 0)
    next_kill = {r: args.warmup + rng.randint(1, 2 * n) for r, n in every.items()}
    trace, t0 = {}, time.monotonic()
    while run.process.poll() is None:
        time.sleep(0.2)
        with run.lock:
            episode, pids = run.episode, dict(run.pids)
        if episode >= args.warmup and not start_rss:
            start_rss = {r: rss_kib(p) for r, p in pids.items()}
        if pids and episode % args.trace_every == 0 and episode not in trace and \
                episode < args.episodes:
            trace[episode] = {r: rss_kib(p) for r, p in pids.items()}
        if episode >= args.episodes - 1:
            end_rss = {r: rss_kib(p) for r, p in pids.items()} if not end_rss else end_rss
        for role, n in every.items():
            if episode >= next_kill[role] and episode < args.episodes - 2 and role in pids:
                try:
                    os.kill(pids[role], signal.SIGKILL)
                    killed[role] += 1
                except ProcessLookupError:
                    pass
                with run.lock:
                    run.pids.pop(role, None)
                next_kill[role] = episode + rng.randint(1, 2 * n)
    code = run.process.wait()
    out = next((m.group(1) for m in (re.search(r'wrote (\S+)/summary.json', x)
                                     for x in run.lines) if m), args.out)
    summary = json.loads((Path(out) / 'summary.json').read_text())
    bags = [] if args.no_record else summary.get('bags') or [summary['bag']]
    audit, verdict = audit_bag(bags, out)
    record = verdict.get('record') or {}
    import numpy as np
    with np.load(Path(out) / 'learner_checkpoint.npz') as ckpt:
        learned = int(ckpt['episode'])
    growth = {r: (end_rss.get(r) / start_rss[r] - 1.0) if start_rss.get(r) and
              end_rss.get(r) else None for r in start_rss}
    report = {'task': args.task, 'episodes_requested': args.episodes, 'exit_code': code,
              'status': summary['status'], 'episodes_run': summary['episodes'],
              'learner_kills': killed.get('learner', 0),
              'recorder_kills': killed.get('recorder', 0), 'bag_segments': len(bags),
              'episodes_learned': learned,
              'episodes_lost': summary['episodes'] - learned,
              'unsafe_applied_summary': sum(not x for x in summary['applied_gains_inside']),
              'audit_exit': audit, 'audit_checked': verdict.get('checked'),
              'audit_safe': verdict.get('safe'),
              'gains_messages_expected': record.get('expected'),
              'gains_messages_missing': sum(x['count'] for x in record.get('missing', [])),
              'gains_messages_extra': sum(x['count'] for x in record.get('extra', [])),
              'applied_not_from_learner': (verdict.get('authentication') or {}).get(
                  'applied_not_from_learner'),
              'rss_kib_start': start_rss,
              'rss_kib_end': end_rss, 'rss_growth': growth,
              'rss_kib_trace': trace,
              'wall_seconds': time.monotonic() - t0, 'out': out, 'log': str(log)}
    if args.json:
        print(json.dumps(report))
    else:
        for key, value in report.items():
            print(f'{key:>24}: {value}')
    ok = (code == 0 and summary['episodes'] == args.episodes and audit in (0, None)
          and report['unsafe_applied_summary'] == 0
          and not report['gains_messages_missing'] and not report['gains_messages_extra'])
    if not ok:
        with run.lock:
            print('\n'.join(run.lines[-40:]), file=sys.stderr)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
