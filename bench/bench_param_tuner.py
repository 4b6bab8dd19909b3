r"""
Tune a running controller through its parameters: pnac-ps against the random search.

Parameter-space PNAC and the random search of the region, at the same number of plant
episodes, through the graph. Each trial is one ``pnac bringup --task-file F`` (the plant
node, the param_tuner, the recorder; pnac_ros.graph.tune_graph) with ``--trial k``: the
tuner spends ``--episodes`` plant episodes (deployment tests and certification included),
then runs ``--evaluate`` held-out pairs of episodes (initial gains, deployed gains) that no
method learns from or selects with. Reported per method: the held-out improvement of the
deployed gains over the initial ones in every trial (median, worst, trials worse than the
initial gains), the plant episodes to the first certified improvement, and from each
trial's bag the audit (gain vectors the plant's controller held outside the region, changes
not from the tuner, sets without an event). Trials run ``--workers`` at a time, each in a
ROS domain of its own.

    python bench/bench_param_tuner.py --task-file two_joint_jtc_task.yaml --trials 20 \
        --episodes 300 --evaluate 5 --workers 2 --json
"""

import argparse
from concurrent.futures import ThreadPoolExecutor
import json
import os
from pathlib import Path
import queue
import statistics
import subprocess
import sys
import tempfile

HERE = Path(__file__).resolve().parents[1]
METHODS = ('pnac-ps', 'random')


def _params(path, episodes, method, evaluate, pairs):
    path.write_text('/**:\n  ros__parameters:\n    task: file\n    seed: 0\n'
                    f'    episodes: {episodes}\nparam_tuner:\n  ros__parameters:\n'
                    f'    tuner_search: {method}\n    evaluate_episodes: {evaluate}\n'
                    f'    certify_pairs: {pairs}\n')
    return path


def run_trial(args, method, trial, domain, root):
    """Run one trial through bringup; return its row."""
    out = root / f'{method}_{trial}'
    params = _params(root / f'{method}_{trial}.yaml', args.episodes, method, args.evaluate,
                     args.certify_pairs)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=str(HERE), ROS_LOG_DIR=str(root / 'logs'))
    cmd = [sys.executable, '-m', 'pnac_ros.cli', 'bringup', '--task-file', args.task_file,
           '--params', str(params), '--trial', str(trial), '--real-time-factor',
           str(args.real_time_factor), '--out', str(out)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True,
                          timeout=args.trial_timeout)
    summary_path = out / 'summary.json'
    if not summary_path.exists():
        return {'method': method, 'trial': trial, 'error': done.stdout[-2000:]}
    s = json.loads(summary_path.read_text())
    certs = [c for c in s.get('certificates', []) if c['deployed']]
    p = (s.get('audit') or {}).get('parameters') or {}
    return {'method': method, 'trial': trial, 'exit': done.returncode, 'status': s['status'],
            'improvement': (s.get('evaluation') or {}).get('improvement'),
            'first_certified_episode': certs[0]['at_episode'] if certs else None,
            'plant_episodes': len(s.get('returns', [])),
            'outside': len(p.get('outside', [])), 'unattributed': len(p.get('unattributed', [])),
            'events_missing': len(p.get('events_missing', [])),
            'held_vectors_checked': p.get('held_vectors_checked', 0),
            'audit_passed': (s.get('audit') or {}).get('passed')}


def table(rows):
    """Return {method: the figures of its trials}."""
    out = {}
    for method in METHODS:
        mine = [r for r in rows if r['method'] == method]
        imp = [r['improvement'] for r in mine if r.get('improvement') is not None]
        first = [r['first_certified_episode'] for r in mine
                 if r.get('first_certified_episode') is not None]
        out[method] = {
            'trials': len(mine), 'evaluated': len(imp),
            'median_improvement': statistics.median(imp) if imp else None,
            'worst_improvement': min(imp) if imp else None,
            'best_improvement': max(imp) if imp else None,
            'worse_than_initial': sum(x < 0 for x in imp),
            'median_episodes_to_certified': statistics.median(first) if first else None,
            'trials_certified': len(first),
            'outside': sum(r.get('outside', 0) for r in mine),
            'unattributed': sum(r.get('unattributed', 0) for r in mine),
            'events_missing': sum(r.get('events_missing', 0) for r in mine),
            'held_vectors_checked': sum(r.get('held_vectors_checked', 0) for r in mine),
            'failed': [r['trial'] for r in mine if r.get('status') != 'completed'],
        }
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--task-file', default='two_joint_jtc_task.yaml')
    parser.add_argument('--trials', type=int, default=20)
    parser.add_argument('--first-trial', type=int, default=0,
                        help='the index of the first trial (more trials of an earlier run)')
    parser.add_argument('--episodes', type=int, default=300)
    parser.add_argument('--evaluate', type=int, default=5)
    parser.add_argument('--certify-pairs', type=int, default=8)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--real-time-factor', type=float, default=10.0)
    parser.add_argument('--trial-timeout', type=float, default=3600.0)
    parser.add_argument('--domain', type=int, default=140, help='first ROS domain id')
    parser.add_argument('--methods', default=','.join(METHODS))
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    methods = args.methods.split(',')
    jobs = [(m, t) for t in range(args.first_trial, args.first_trial + args.trials)
            for m in methods]
    with tempfile.TemporaryDirectory(prefix='pnac-param-bench-') as tmp:
        root = Path(tmp)
        free = queue.Queue()
        for i in range(args.workers):       # a trial holds its domain until it ends
            free.put(args.domain + i)

        def job(method, trial):
            domain = free.get()
            try:
                return run_trial(args, method, trial, domain, root)
            finally:
                free.put(domain)
        with ThreadPoolExecutor(args.workers) as pool:
            rows = list(pool.map(lambda mt: job(*mt), jobs))
    result = {'task_file': args.task_file, 'episodes': args.episodes,
              'evaluate_pairs': args.evaluate, 'trials': args.trials,
              'table': table(rows), 'rows': rows}
    print(json.dumps(result, indent=1) if args.json else json.dumps(result['table'], indent=1))
    return 0 if all(v['outside'] == 0 for v in result['table'].values()) else 1


if __name__ == '__main__':
    sys.exit(main())
