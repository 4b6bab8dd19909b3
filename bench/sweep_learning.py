"""
The sweep that chose the learners' shipped defaults: settings x training trials (not a test).

Every setting of a grid (a JSON file: {"base": {...}, "grid": [{name: [values, ...]}, ...]},
each grid entry a cartesian product over its lists, applied on top of "base" and the task's
parameter file) trains --trials trials of --episodes episodes with algorithm pnac on the
*training* seed --seed (default 100; the README's figures use the parameter file's seed, 0)
(a setting may name another "algorithm", e.g. pnac-ps: bench/sweeps/joint_search.json),
then evaluates the gains after each --at episode count and at the end on --eval-episodes
held-out episodes (pnac_ros.experiment.evaluate, with the exploration noise and without).
The same settings serve pnac, pnac-e and nac: they differ only in the projection.
Per setting it prints: falls and episodes outside the region during training, and per
evaluated count the median over trials of the evaluation return, of the relative
improvement over the initial gains and (where the region file has a reference optimum)
of the fraction of the available improvement, then every trial's final relative
improvement (with noise and noise-free), the worst trial and how many trials end worse
than the initial gains.
Settings are ranked by the mean of those medians over the evaluated counts (fraction
where known, else relative improvement, with noise); a setting with a fall or an episode
outside the region ranks last. The parameter file is the task's (config/TASK.yaml, or
config/joint.yaml for a task file without one) unless --params names another; a
setting {} is that file's own defaults.
Usage: python bench/sweep_learning.py bench/sweeps/ubot.json [--task ubot] [--trials 8]
       [--episodes 100] [--at 30] [--eval-episodes 10] [--workers 2] [--params FILE]
       [--out FILE]
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import itertools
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
from pnac_ros.config.regions import load_reference, load_safe_region  # noqa: E402
from pnac_ros.config.tasks import default_params, get_task  # noqa: E402
from pnac_ros.experiment.assessment import baseline, summarise_evaluation  # noqa: E402
from pnac_ros.experiment.run import runner  # noqa: E402


def settings(spec):
    """Return the list of override dicts of a sweep spec (base + each product)."""
    out = []
    for product in spec['grid']:
        names = list(product)
        for values in itertools.product(*(product[n] for n in names)):
            out.append(dict(spec.get('base', {}), **dict(zip(names, values))))
    return out


def _params(task, overrides, seed, params_file=None):
    name = params_file or default_params(task)
    return load_parameters(name, overrides=dict({'algorithm': 'pnac', **overrides},
                                                seed=seed, task=task))


def _trial(args):
    task, overrides, seed, trial, episodes, evaluate, params_file = args
    p = _params(task, overrides, seed, params_file)
    record = runner(p)(p, trial, episodes, evaluate=evaluate)
    for key in ('gains', 'returns', 'statuses', 'iterates'):
        record.pop(key, None)
    record['falls'], record['outside'] = sum(record.pop('fell')), sum(record.pop('outside'))
    return record


def _baseline(args):
    task, sigma, seed, episodes, params_file = args
    p = _params(task, {'sigma': sigma}, seed, params_file)
    region_file = p['safe_region_file'] or get_task(task).safe_region_file
    _, theta0 = load_safe_region(region_file)
    reference, _ = load_reference(region_file)
    return sigma, baseline(p, theta0, reference, episodes)


def score(summary):
    """Mean over the evaluated counts of the median fraction (or relative improvement)."""
    values = [s['median_fraction'] if s['median_fraction'] is not None
              else s['median_relative'] for s in summary['noise'].values()]
    return float(np.mean(values))


def run(spec, task, trials, episodes, at, eval_episodes, workers, seed, params_file=None):
    """Run the sweep; return the ranked rows."""
    configs = settings(spec)
    evaluate = {'episodes': eval_episodes, 'at': at}
    sigmas = sorted({_params(task, c, seed, params_file)['sigma'] for c in configs})
    jobs = [(task, c, seed, t, episodes, evaluate, params_file) for c in configs
            for t in range(trials)]
    ctx = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        bases = dict(pool.map(_baseline, [(task, s, seed, eval_episodes, params_file)
                                          for s in sigmas]))
        records = list(pool.map(_trial, jobs))
    rows = []
    for i, c in enumerate(configs):
        rs = records[i * trials:(i + 1) * trials]
        for r in rs:
            r['algorithm'] = 'pnac'
        sigma = _params(task, c, seed, params_file)['sigma']
        ev = summarise_evaluation(rs, bases[sigma])['pnac']
        bad = sum(r['falls'] + r['outside'] for r in rs)
        rows.append({'settings': c, 'falls': sum(r['falls'] for r in rs),
                     'outside': sum(r['outside'] for r in rs), 'evaluation': ev,
                     'score': score(ev) if not bad else None,
                     'steps_per_second': float(np.mean([r['steps_per_second'] for r in rs]))})
    return sorted(rows, key=lambda row: -np.inf if row['score'] is None else -row['score']), \
        bases


def _line(row):
    parts = []
    for mode in ('noise', 'noise_free'):
        for key, s in row['evaluation'][mode].items():
            frac = '' if s['median_fraction'] is None else f' f {s["median_fraction"]:.3f}'
            parts.append(f'{mode[:6]}@{key} {s["median_return"]:.4f} '
                         f'rel {s["median_relative"]:+.3f}{frac}')
    trials = []
    for mode in ('noise', 'noise_free'):
        rel = row['evaluation'][mode]['final']['relative']
        trials.append(f'{mode[:6]} final per trial [{", ".join(f"{x:+.3f}" for x in rel)}] '
                      f'worst {min(rel):+.3f}, {sum(x < 0.0 for x in rel)}/{len(rel)} worse '
                      f'than the initial gains')
    head = 'unsafe' if row['score'] is None else f'{row["score"]:.3f}'
    return (f'{head:>7}  falls {row["falls"]} outside {row["outside"]}  '
            f'{json.dumps(row["settings"], sort_keys=True)}\n         ' + '; '.join(parts) +
            ''.join(f'\n         {t}' for t in trials))


def main(argv=None):
    """Parse the arguments, run the sweep, print the ranking, write --out."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('spec', help='sweep JSON (bench/sweeps/)')
    ap.add_argument('--task', default=None, help="task (default: the spec's task)")
    ap.add_argument('--trials', type=int, default=8)
    ap.add_argument('--episodes', type=int, default=None)
    ap.add_argument('--at', default=None, help='comma-separated episode counts')
    ap.add_argument('--eval-episodes', type=int, default=10)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--seed', type=int, default=100, help='training seed (not the README one)')
    ap.add_argument('--params', default=None, help="parameter file (default: the task's)")
    ap.add_argument('--out', default=None)
    args = ap.parse_args(argv)
    spec = json.loads(Path(args.spec).read_text())
    task = args.task or spec['task']
    episodes = args.episodes or spec['episodes']
    at = [int(k) for k in (args.at or spec.get('at', '')).split(',') if k]
    start = time.perf_counter()
    rows, bases = run(spec, task, args.trials, episodes, at, args.eval_episodes, args.workers,
                      args.seed, args.params)
    seconds = time.perf_counter() - start
    print(f'{task}: {len(rows)} settings x {args.trials} trials x {episodes} episodes, '
          f'training seed {args.seed}, {args.eval_episodes} evaluation episodes, '
          f'{seconds:.0f} s, parameters {args.params or default_params(task)}')
    for sigma, b in bases.items():
        print(f'sigma {sigma:g}: initial {b["noise"]["initial"]:.4f} / '
              f'{b["noise_free"]["initial"]:.4f} noise-free, reference '
              f'{b["noise"]["reference"]} / {b["noise_free"]["reference"]}')
    for row in rows:
        print(_line(row))
    if args.out:
        Path(args.out).write_text(json.dumps({'task': task, 'trials': args.trials,
                                              'episodes': episodes, 'seed': args.seed,
                                              'seconds': seconds, 'baselines': bases,
                                              'rows': rows}, indent=1, default=float))
    return 0


if __name__ == '__main__':
    sys.exit(main())
