"""
Benchmark: `pnac experiment`'s executors, the local process pool against Ray (not a test).

The same experiment (arm task, pnac, --trials trials of --episodes episodes, seed 0) runs
on the local pool of --workers processes and then as Ray tasks on a local Ray instance of
--workers CPUs, one after the other in this run; wall time of each (Ray's includes
starting and stopping its instance, as a user's command pays it), their ratio, and whether
the records are equal (timing fields aside). Targets: equal records, Ray within 1.3x.
Usage: python bench/bench_executors.py [--trials 8] [--episodes 20] [--workers 2] [--json]
"""

import argparse
import json
from pathlib import Path
import sys
import time

try:
    from pnac_ros.experiment.run import run_experiment, untimed
except ImportError:                 # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pnac_ros.experiment.run import run_experiment, untimed
from pnac_ros.config.params import load_parameters


def main(argv=None):
    """Run both executors; print a line (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--trials', type=int, default=8)
    parser.add_argument('--episodes', type=int, default=20)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    params = load_parameters('arm.yaml', overrides={'seed': 0})
    out = {}
    for executor in ('local', 'ray'):
        start = time.perf_counter()
        records = run_experiment(params, ['pnac'], args.trials, args.episodes,
                                 workers=args.workers, progress=False, executor=executor)
        out[executor] = (time.perf_counter() - start, untimed(records))
    result = {'trials': args.trials, 'episodes': args.episodes, 'workers': args.workers,
              'local_seconds': out['local'][0], 'ray_seconds': out['ray'][0],
              'ray_over_local': out['ray'][0] / out['local'][0],
              'equal_records': out['ray'][1] == out['local'][1]}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f'{args.trials} trials x {args.episodes} episodes, {args.workers} workers: local '
              f'{result["local_seconds"]:.1f} s, ray {result["ray_seconds"]:.1f} s, ratio '
              f'{result["ray_over_local"]:.2f}, records equal: {result["equal_records"]}')
    return 0 if result['equal_records'] else 1


if __name__ == '__main__':
    sys.exit(main())
