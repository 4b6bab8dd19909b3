"""
Time SafeOptSwarm's block iterations on the arm's settings with a synthetic return (no sim).

The worker (bench/peer/safeopt_worker.py, the peer environment) runs with the settings
bench/bench_peer.py --task arm uses (measured at the initial gains, as there) and is told,
instead of a block's mean return, f(x) = mean - |(x - x0) / side|^2 plus noise of the
measured block standard deviation; an iteration is one next and one observe, as for one
block of the benchmark. Prints the worker's own seconds per iteration at every --every-th
observation count (the GP holds that many points) and their total: the SafeOpt share of
one arm trial of --iterations blocks (the reaches themselves come on top).
Usage: python bench/peer/time_swarm.py [--iterations 100] [--every 10] [--json]
"""

import argparse
import json
import os
from pathlib import Path
import sys

os.environ.update(OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1')
BENCH = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(BENCH))

import numpy as np  # noqa: E402
from peer import trials  # noqa: E402
from peer.settings import safeopt_settings, TASKS  # noqa: E402
from pnac_ros.config.regions import load_safe_region  # noqa: E402

PYTHON = BENCH / 'peer' / '.venv' / 'bin' / 'python'


def main(argv=None):
    """Run the fake loop; print the seconds per iteration."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--iterations', type=int, default=100)
    parser.add_argument('--every', type=int, default=10)
    parser.add_argument('--safeopt-python', default=str(PYTHON))
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    settings = dict(safeopt_settings('arm')[0]['safeopt-swarm'])
    settings.pop('floor'), settings.pop('block')
    _, x0 = load_safe_region(TASKS['arm']['region'])
    side = np.array([hi - lo for lo, hi in settings['bounds']])
    rng = np.random.default_rng(0)

    def f(x):
        return float(settings['mean'] - np.sum(((np.asarray(x) - x0) / side) ** 2)
                     + rng.normal(0.0, settings['threshold']))
    client = trials.SafeOptClient(args.safeopt_python)
    seconds = []
    try:
        client.ask('init', x0=x0.tolist(), y0=f(x0), seed=0, **settings)
        for _ in range(args.iterations):
            answer = client.ask('next')
            if 'error' in answer:
                raise RuntimeError(answer['error'])
            told = client.ask('observe', x=answer['x'], y=f(answer['x']))
            seconds.append(answer['seconds'] + told['seconds'])
    finally:
        client.close()
    result = {'observations': list(range(1, args.iterations + 1)), 'seconds': seconds,
              'total_seconds': sum(seconds)}
    if args.json:
        print(json.dumps(result))
        return 0
    for k in range(0, args.iterations, args.every):
        print(f'{k + 1:>4} observations in the GP: {seconds[k]:.3f} s per block iteration')
    print(f'{args.iterations} iterations: {sum(seconds):.1f} s in all')
    return 0


if __name__ == '__main__':
    sys.exit(main())
