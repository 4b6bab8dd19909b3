"""
The reference optimum of a two-gain task: the best gains inside its safe region (not a test).

A grid search with the experiment's own evaluation (pnac_ros.experiment.evaluate: fixed
gains, evaluation episodes with the training exploration noise, common random numbers
across all points), on search seeds distinct from the evaluation seeds that the experiment
reports on (--seed, default 1000; the experiment evaluates with the parameter file's seed):
1. a coarse grid over the region's bounding box, --coarse points per side, the points
   inside the region, --episodes episodes each;
2. a fine grid of --fine x --fine points around the coarse best (one coarse cell each
   side, clipped to the region), --fine-episodes episodes each.
--noise-free judges every point without exploration noise (the mean action K e, as the
deployed controller runs and as the experiment's 'noise_free' figures are measured): the
optimum of the noise-free return, the safe-region YAML's ``reference_noise_free``.
Prints the best point of each stage with its mean return and the five runners-up, and
the `reference:` (or `reference_noise_free:`) entry for the safe-region YAML; --out FILE
writes everything as JSON.
Usage: python bench/reference_optimum.py [--task ubot] [--params FILE] [--workers 2]
       [--coarse 29] [--episodes 20] [--fine 9] [--fine-episodes 100] [--seed 1000]
       [--noise-free]
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import multiprocessing
import os
from pathlib import Path
import sys
import time

os.environ.update(OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1')
ROOT = Path(__file__).resolve().parents[1]
try:
    import pnac_ros  # noqa: F401
except ImportError:                 # a source checkout that is not installed
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from pnac_ros.config.params import load_parameters  # noqa: E402
from pnac_ros.config.regions import load_safe_region  # noqa: E402
from pnac_ros.config.tasks import get_task  # noqa: E402
from pnac_ros.experiment.evaluate import evaluate_gains  # noqa: E402


def _chunk(args):
    params, gains, episodes, noise = args
    return [r['mean'] for r in evaluate_gains(params, gains, episodes, noise=noise)]


def evaluate_grid(params, points, episodes, workers, noise=True):
    """Return the mean evaluation return of every point (in order), over `workers`."""
    chunks = [points[i::workers * 4] for i in range(workers * 4)]
    ctx = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        results = list(pool.map(_chunk, [(params, c, episodes, noise) for c in chunks]))
    means = np.empty(len(points))
    for i, res in enumerate(results):
        means[i::workers * 4] = res
    return means


def grid(region, lo, hi, count):
    """Return the points of a count x count grid over [lo, hi] that lie inside `region`."""
    axes = [np.linspace(lo[i], hi[i], count) for i in range(2)]
    pts = [np.array([x, y]) for x in axes[0] for y in axes[1]]
    return [p for p in pts if region.contains(p)], (hi - lo) / (count - 1)


def _stage(params, points, episodes, workers, noise):
    means = evaluate_grid(params, points, episodes, workers, noise)
    order = np.argsort(-means)
    return {'points': len(points), 'episodes': episodes,
            'best': points[order[0]].tolist(), 'best_return': float(means[order[0]]),
            'runners_up': [[points[i].tolist(), float(means[i])] for i in order[1:6]]}


def main(argv=None):
    """Run both stages; print and optionally write the result."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--task', default='ubot')
    ap.add_argument('--params', default=None, help='parameter file (default config/TASK.yaml)')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--coarse', type=int, default=29)
    ap.add_argument('--episodes', type=int, default=20)
    ap.add_argument('--fine', type=int, default=9)
    ap.add_argument('--fine-episodes', type=int, default=100)
    ap.add_argument('--seed', type=int, default=1000, help='search seed (not the eval seed)')
    ap.add_argument('--out', default=None)
    ap.add_argument('--noise-free', action='store_true',
                    help='judge the points without exploration noise (mean action)')
    args = ap.parse_args(argv)
    params = load_parameters(args.params or f'{args.task}.yaml',
                             overrides={'seed': args.seed, 'task': args.task})
    region, _ = load_safe_region(params['safe_region_file']
                                 or get_task(args.task).safe_region_file)
    if region.n != 2:
        raise SystemExit(f'{args.task}: a grid search needs two gains, the region has '
                         f'{region.n}')
    from pnac_ros.sims.ubot_linear import vertices
    corners = np.array(vertices(region.A, region.b))
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    start = time.perf_counter()
    points, cell = grid(region, lo, hi, args.coarse)
    noise = not args.noise_free
    coarse = _stage(params, points, args.episodes, args.workers, noise)
    centre = np.array(coarse['best'])
    fine_points, _ = grid(region, np.maximum(lo, centre - cell), np.minimum(hi, centre + cell),
                          args.fine)
    fine = _stage(params, fine_points, args.fine_episodes, args.workers, noise)
    result = {'task': args.task, 'sigma': params['sigma'], 'noise': noise,
              'search_seed': args.seed,
              'coarse': coarse, 'fine': fine, 'seconds': time.perf_counter() - start}
    print(json.dumps(result, indent=1))
    names = region.gain_names
    gains = ', '.join(f'{n}: {v:.4g}' for n, v in zip(names, fine['best']))
    key = 'reference' if noise else 'reference_noise_free'
    print(f'\n{key}:\n  gains: {{{gains}}}')
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
