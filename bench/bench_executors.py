"""
Benchmark: `pnac experiment`'s executors, the local process pool against Ray (not a test).

The same experiment (arm task, pnac, --trials trials of --episodes episodes, seed 0) runs
on the local pool of --workers processes, then as Ray tasks on a local Ray instance of
--workers CPUs that the command starts and stops (as `pnac experiment --executor ray`
without --address pays it), then on a Ray instance that is already running (as with
--address: started here before the clock starts, stopped after it ends), one after the
other in this run; wall time of each, the ratios to the local pool, Ray's start and stop
(the difference of the two Ray runs), and whether all records are equal (timing fields
aside). Targets: equal records, Ray (running instance) within 1.3x of the local pool.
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

    def timed(label, executor):
        start = time.perf_counter()
        records = run_experiment(params, ['pnac'], args.trials, args.episodes,
                                 workers=args.workers, progress=False, executor=executor)
        out[label] = (time.perf_counter() - start, untimed(records))

    timed('local', 'local')
    timed('ray', 'ray')
    import ray
    ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
    try:
        timed('ray_running', 'ray')         # run_experiment leaves a running instance up
    finally:
        ray.shutdown()
    local = out['local'][0]
    result = {'trials': args.trials, 'episodes': args.episodes, 'workers': args.workers,
              'local_seconds': local, 'ray_seconds': out['ray'][0],
              'ray_running_seconds': out['ray_running'][0],
              'ray_over_local': out['ray'][0] / local,
              'ray_running_over_local': out['ray_running'][0] / local,
              'ray_start_stop_seconds': out['ray'][0] - out['ray_running'][0],
              'equal_records': out['ray'][1] == out['local'][1] == out['ray_running'][1]}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f'{args.trials} trials x {args.episodes} episodes, {args.workers} workers: local '
              f'{local:.1f} s; ray {result["ray_seconds"]:.1f} s (ratio '
              f'{result["ray_over_local"]:.2f}, its start and stop included); ray on a '
              f'running instance {result["ray_running_seconds"]:.1f} s (ratio '
              f'{result["ray_running_over_local"]:.2f}); records equal: '
              f'{result["equal_records"]}')
    return 0 if result['equal_records'] else 1


if __name__ == '__main__':
    sys.exit(main())
