"""
Benchmark: PNAC against SafeOpt, NAC and a random search tuning PD gains (not a test).

Each method gets the same budget of --episodes episodes from the same initial safe gains,
in --seeds trials; trial t of every method sees the same episode seeds and the same
exploration-noise stream (bench/peer/trials.py). PNAC and NAC are our runner's agents
(pnac_ros.experiment.trial.run_trial) with the task's parameter file (config/ubot.yaml,
config/arm.yaml, config/panda.yaml; two_joint: config/joint.yaml), unchanged: PNAC is not
tuned here. SafeOpt (safeopt 0.16, GPy 1.13.2, in its own environment bench/peer/.venv)
chooses the gains of each block of episodes and is told the block's mean return. A last
method, initial, runs the initial gains throughout (no tuning): the baseline.
random-search, on every task (bench/peer/random_search.py): N uniform points of our safe
region (hit-and-run, pnac_ros.core.hit_and_run), point k judged on the trial's episode k,
the best one deployed only if a certified paired test against the initial gains
(pnac_ros.core.deployment.CertifiedDeployment, delta --delta) passes on P pairs of
episodes; N + 2 P = --episodes (P = --rs-pairs, default episodes // 10, at least 2).

--task ubot (default: 20 seeds x 100 episodes, 10 evaluation episodes): the two gains kp,
kd (config/ubot_safe_region.yaml, initial kp 35, kd 6); a block is one episode; SafeOpt
on a 100 x 100 grid of a box:
  safeopt         the box around our safe region (kp 20 .. 160, kd 1.31 .. 11.3): the same
                  prior knowledge as ours, in the form SafeOpt takes (its corners lie
                  outside the polygon's slanted rows);
  safeopt-region  the points of that same grid that lie inside our region (A x <= b):
                  SafeOpt given our region itself as its domain;
  safeopt-wide    kp 0 .. 200, kd 0 .. 16: a plausible box with no region behind it.
--task arm (default: 10 seeds x 1000 reaches, 100 evaluation reaches): the 24 gains of
config/arm_safe_region.yaml; 200-step reaches, no falls ("outside": gains outside our
region). A single reach's return is very noisy and PNAC updates once per B reaches
(config/arm.yaml: update_episodes 5; with a step count update_every instead, that many
steps' worth of reaches; 10 if that is not a whole number), so a block is B reaches:
  safeopt-swarm   SafeOptSwarm (no grid in 24 dimensions) over the box around our region
                  (|kp| <= 1, |kd| <= 1 for the shoulder-error l1 pairs, 0.6 for the elbow
                  error ones, the boxes of the monoarticular elbow muscles); swarm_size 20,
                  the package default; its deployable gains: the greedy swarm's best point.
--task panda (default: 4 seeds x 200 episodes, 10 evaluation episodes): the 14 gains of
config/panda_safe_region.yaml (config/panda_task.yaml); PNAC updates every episode, so a
block is one episode:
  safeopt-swarm   as on the arm: SafeOptSwarm over the box around our region.
--task two_joint (default: 10 seeds x 100 episodes): the 4 gains of
config/two_joint_safe_region.yaml; pnac, nac, random-search, initial (no SafeOpt).
On the joint tasks 'falls' are episodes ended at a joint limit.
SafeOpt's settings (bench/peer/settings.py), measured at the initial gains over 10 blocks
(the training episodes of trial index 20000, which no trial uses; printed):
  fmin        SafeOpt's safety threshold J_min. Its authors define safety as the return
              staying above J_min, with the initial controller above it ("given an
              initial, low-performance controller ... only explores new controller
              parameters whose performance lies above a safe performance threshold with
              high probability", Berkenkamp et al., ICRA 2016); they give it in the units
              of the task. Ours: twice the initial gains' cost (2 x their mean return
              over the blocks), i.e. "no block worse than twice the cost of the controller
              we started from"; every uBot fall (return < -170) is far below it.
  beta        2, the package default (confidence interval mean +- 2 std).
  kernel      Matern 3/2 (ARD) with fixed hyperparameters from prior knowledge, not
              fitted (the package's examples fix them too): lengthscales a fifth of each
              side of the box; prior mean the initial gains' mean return; variance, uBot:
              1 (the spread of returns near the initial gains, about -1 .. -3); arm: the
              variance of the single reaches in the measured blocks (std about 0.3 around
              -0.5), the spread of returns near the initial gains. In both, 2 prior std
              exceed the initial mean's distance to fmin: far from its data SafeOpt does
              not trust a point, so its safe set starts around the initial gains.
  noise_var   the variance of a block's mean return at fixed gains over episode seeds and
              exploration noise: the measured blocks' (one episode each on the uBot).
  threshold   the standard deviation of a block's mean return (the package README:
              expanders with a confidence interval smaller than `threshold` are skipped;
              "typical values are the noise standard deviation").
  floor       the block returns SafeOpt is told are clipped at fmin - 2 prior std (uBot:
              fmin - 2): a fall's -340 would otherwise swamp a GP scaled for returns of
              -1 .. -3. The records keep every episode's true return.
After training, each trial's deployed gains (trials.deployed_gains: record['deployed_gains']
when the method certified its deployment, the random search and PNAC once run_trial records
deployments; else the final gains: PNAC's last iterate, SafeOpt's get_maximum(), the safe
grid point with the best lower bound, SafeOptSwarm's greedy swarm's best point) are
evaluated by pnac_ros.experiment.evaluate.evaluate_gains on --eval-episodes held-out
episodes, the same for every method and trial (common random numbers), with the training
noise and without it (noise-free); so are the initial gains, for the relative improvement.
Method: every (method, trial) job on a pool of --workers processes (or, --executor ray, as
Ray tasks on a local Ray instance of --workers CPUs or the cluster at --address: the same
records, timing fields aside); timing per episode with
perf_counter inside each job (learner's own time: our agent's calls; SafeOpt's requests in
the worker spread over the block's episodes, the pipe excluded and reported apart).
The table per method (bench/peer/report.py): the median, worst and count below zero over
trials of the deployed gains' held-out improvement over the initial gains, and the plant
episodes to the first certified deployment.
Output: the table, --out/peer.json (every record), --out/peer_returns.png.
--task-file FILE: a joint task file of your own robot (config/joint.yaml, the region its
task.safe_region names; 4 seeds x 150 episodes; pnac, pnac-ps, nac, random-search, initial).
pnac-ps (every task): PNAC with exploration in parameter space (pnac_ros.core.param_space;
pnac_ros.experiment.param_trial): symmetric pairs of fixed gains inside the region, each
episode noise-free; its deployment tests are PNAC's.
Usage: python bench/bench_peer.py [--task ubot|arm|panda|two_joint | --task-file F] [--seeds N]
       [--episodes N] [--eval-episodes N] [--rs-pairs P] [--delta D] [--workers 2]
       [--executor local|ray] [--address ADDR] [--methods a,b,...] [--out DIR] [--json]
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import os
from pathlib import Path
import sys
import time

# one core per job: BLAS must not start threads of its own (set before numpy loads)
os.environ.update(OPENBLAS_NUM_THREADS='1', OMP_NUM_THREADS='1')
ROOT = Path(__file__).resolve().parents[1]
try:
    import pnac_ros  # noqa: F401
except ImportError:                 # a source checkout that is not installed
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from peer import random_search, report, trials  # noqa: E402
from peer.settings import FILE_METHODS, safeopt_settings, task_entry, TASKS  # noqa: E402
from pnac_ros.config.regions import load_safe_region  # noqa: E402
from pnac_ros.experiment.evaluate import evaluate_gains  # noqa: E402
from pnac_ros.experiment.ray_tasks import ray_map  # noqa: E402

METHODS = TASKS['ubot']['methods']
DEFAULT_PYTHON = ROOT / 'bench' / 'peer' / '.venv' / 'bin' / 'python'


def evaluation(task, gains, episodes, prefix='final'):
    """Return the evaluation of `gains` on the held-out episodes, with noise and without."""
    params, out = trials.params(task), {}
    for suffix, noise in (('', True), ('_noise_free', False)):
        res, = evaluate_gains(params, [gains], episodes, noise=noise)
        out[f'{prefix}_returns{suffix}'] = res['returns']
        out[f'{prefix}_falls{suffix}'] = res['falls']
    return out


def job(task, method, trial, episodes, eval_episodes, python, settings, search=None):
    """Run one (method, trial): train, then evaluate the deployed gains."""
    start = time.perf_counter()
    if method == random_search.METHOD:
        rec = random_search.run_random_search(task, trial, episodes, **(search or {}))
    elif method in settings:
        rec = trials.run_safeopt(task, trial, episodes, python, settings[method])
        rec['method'] = method
    elif method == 'initial':
        rec = trials.run_initial(task, trial, episodes)
    else:
        rec = trials.run_ours(task, method, trial, episodes)
    rec['wall_seconds'] = time.perf_counter() - start
    region, _ = load_safe_region(task_entry(task)['region'])
    deployed = trials.deployed_gains(rec)
    rec['final_gains_safe'] = bool(region.contains(deployed))
    rec.update(evaluation(task, deployed, eval_episodes))
    if method in ('pnac', 'pnac-ps', 'nac') and 'deployed_gains' in rec:   # the last iterate
        same = deployed == rec['final_gains']
        rec.update({k.replace('final', 'last_iterate'): v for k, v in rec.items()
                    if k.startswith('final_returns') or k.startswith('final_falls')} if same
                   else evaluation(task, rec['final_gains'], eval_episodes, 'last_iterate'))
    return rec


def _call(name, *args):
    """Run `job` or `evaluation` by name (one function for every Ray task)."""
    return {'job': job, 'evaluation': evaluation}[name](*args)


def _run_all(args, settings, theta0):
    """Return (records in the jobs' order, the initial gains' evaluation)."""
    search = {'pairs': args.rs_pairs, 'delta': args.delta}
    calls = [('job', args.task, m, t, args.episodes, args.eval_episodes, args.safeopt_python,
              settings, search) for t in range(args.seeds) for m in args.methods]
    calls.append(('evaluation', args.task, theta0.tolist(), args.eval_episodes))
    if args.executor == 'ray':
        # The workers import bench/peer and this checkout's pnac_ros, one BLAS thread each.
        path = os.pathsep.join(p for p in (str(ROOT / 'bench'), str(ROOT),
                                           os.environ.get('PYTHONPATH')) if p)
        results = ray_map(_call, calls, args.workers, args.address, env_vars={
            'PYTHONPATH': path, 'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1'})
    else:
        with ProcessPoolExecutor(args.workers) as pool:
            futures = [pool.submit(_call, *c) for c in calls]
            results = [f.result() for f in futures]
    return results[:-1], results[-1]


def _arguments(argv):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--task', choices=sorted(TASKS), default='ubot')
    parser.add_argument('--task-file', metavar='FILE',
                        help='a joint task file (a robot of yours; its region from '
                             'pnac joint-region): replaces --task; default 4 seeds x 150 '
                             'episodes, methods ' + ','.join(FILE_METHODS))
    parser.add_argument('--seeds', type=int, help='trials per method (ubot 20, arm 10)')
    parser.add_argument('--episodes', type=int, help='per trial (ubot 100, arm 1000)')
    parser.add_argument('--eval-episodes', type=int, help='held-out (ubot 10, arm 100)')
    parser.add_argument('--rs-pairs', type=int, help='random search: certification pairs '
                        '(2 plant episodes each) out of --episodes; the rest are judged '
                        'points (default episodes // 10, at least 2)')
    parser.add_argument('--delta', type=float, default=random_search.DELTA,
                        help="random search: the certified test's level (one test)")
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--executor', choices=('local', 'ray'), default='local',
                        help='local: a process pool; ray: Ray tasks (pip install -r '
                        'requirements-ray.txt)')
    parser.add_argument('--address', help='with --executor ray: the Ray cluster to join '
                        '(default: a local instance of --workers CPUs)')
    parser.add_argument('--methods', help="default: all of the task's (" + '; '.join(
        f'{name}: {",".join(task["methods"])}' for name, task in TASKS.items()) + ')')
    parser.add_argument('--safeopt-python', default=str(DEFAULT_PYTHON))
    parser.add_argument('--out', help='default runs/bench_peer (ubot), runs/bench_peer_TASK')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    if args.task_file:
        args.task = str(Path(args.task_file).resolve())
    task = task_entry(args.task)
    for name in ('seeds', 'episodes', 'eval_episodes'):
        if getattr(args, name) is None:
            setattr(args, name, task[name])
    args.out = Path(args.out or ROOT / 'runs' / task['out'])
    known = task['methods']
    args.methods = [m.strip() for m in (args.methods or ','.join(known)).split(',')
                    if m.strip()]
    unknown = sorted(set(args.methods) - set(known))
    if unknown:
        parser.error(f'--methods: unknown for --task {args.task}: {unknown} (known: '
                     f'{", ".join(known)})')
    if args.address and args.executor != 'ray':
        parser.error('--address is for --executor ray')
    if args.seeds < 1 or args.episodes < 1 or args.eval_episodes < 1:
        parser.error('need --seeds, --episodes and --eval-episodes >= 1')
    if random_search.METHOD in args.methods:
        try:
            random_search.split(args.episodes, args.rs_pairs)
        except ValueError as exc:
            parser.error(f'--episodes {args.episodes}, --rs-pairs: {exc}')
        if not 0.0 < args.delta < 1.0:
            parser.error(f'--delta must be in (0, 1), got {args.delta}')
    if (any(m.startswith('safeopt') for m in args.methods)
            and not Path(args.safeopt_python).exists()):
        parser.error(f'--safeopt-python {args.safeopt_python} does not exist: make the peer '
                     'environment with `make bench-env` (bench/peer/requirements.txt)')
    return args


def main(argv=None):
    """Run every method and trial; print the table (or JSON) and write the record."""
    args = _arguments(argv)
    start = time.perf_counter()
    settings, initial = safeopt_settings(args.task)
    _, theta0 = load_safe_region(task_entry(args.task)['region'])
    records, baseline = _run_all(args, settings, theta0)
    window = report.window(args.task, initial['block'])
    best, rows = report.summarise(records, args.methods, baseline, window)
    args.out.mkdir(parents=True, exist_ok=True)
    result = {'task': args.task, 'best': best, 'rows': rows, 'safeopt': settings,
              'initial_return': initial, 'initial_evaluation': baseline, 'window': window,
              'seeds': args.seeds, 'episodes': args.episodes,
              'eval_episodes': args.eval_episodes, 'seconds': time.perf_counter() - start}
    if (args.out / 'peer.json').exists():       # the previous run's record is kept, once
        (args.out / 'peer.json').replace(args.out / 'peer.previous.json')
    (args.out / 'peer.json').write_text(json.dumps(dict(result, records=records)) + '\n')
    report.plot(records, args.methods, args.out / 'peer_returns.png', args.task, window)
    if args.json:
        print(json.dumps(result))
        return 0
    print(report.table(best, rows, window))
    if random_search.METHOD in args.methods:
        n, pairs = random_search.split(args.episodes, args.rs_pairs)
        print(f'random search: {n} judged points + {pairs} certification pairs ({2 * pairs} '
              f'plant episodes) = {args.episodes} episodes per trial; delta {args.delta}')
    unit = 'episodes' if initial['block'] == 1 else f'blocks of {initial["block"]} episodes'
    fmin = f' (SafeOpt fmin {2 * initial["mean"]:.3f})' if settings else ''
    print(f'initial gains: return {initial["mean"]:.3f} +- {initial["std"]:.3f} over '
          f'{initial["episodes"]} {unit}{fmin}; held-out '
          f'evaluation {sum(baseline["final_returns"]) / args.eval_episodes:.3f} '
          f'({args.eval_episodes} episodes); {args.seeds} trials x {args.episodes} '
          f'episodes per method, {result["seconds"]:.0f} s; {args.out}/peer.json, '
          f'{args.out}/peer_returns.png')
    return 0


if __name__ == '__main__':
    sys.exit(main())
