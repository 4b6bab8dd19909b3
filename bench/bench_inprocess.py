"""
Benchmark: in-process training speed per task, and what the learner adds (not a test).

For each task (uBot, FES arm) one trial trains with the shipped parameters (config/TASK.yaml,
algorithm pnac) on one core, and three figures are measured side by side in this run:
  steps/s     control steps per second of the whole loop: simulator + PD policy sampling +
              critic + Fisher + actor (the number the targets speak of);
  sim only    the same simulator driven by the same PD gains, no learner;
  ratio       learner cost per step / simulator cost per step.
Method: one warm-up episode (excluded), then E episodes (--episodes, default 5 uBot, 40
arm), each timed with perf_counter; the median over episodes of steps / seconds is
reported. Targets: uBot >= 40,000 and arm >= 20,000 steps/s (learner cost at most 1.25x
and 0.75x the simulator step).
Usage: python bench/bench_inprocess.py [--json] [--episodes-scale F]
"""

import argparse
import json
from pathlib import Path
import statistics
import sys
import time

try:
    from pnac_ros.experiment.trial import Trial
except ImportError:                 # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pnac_ros.experiment.trial import Trial
from pnac_ros.config.params import load_parameters
from pnac_ros.config.seeding import episode_seed

TASKS = {'ubot': (5, 40000), 'arm': (40, 20000)}


def _sim_only(run, k):
    """Run episode k with the policy's mean action only: simulator + features, no learner."""
    spec, env, theta = run.spec, run.env, run.agent.theta
    K = theta.reshape(spec.n_actions, spec.n_features)
    obs, _ = env.reset(seed=episode_seed(0, 0, k))
    steps = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(K @ spec.features(obs))
        steps += 1
        if terminated or truncated:
            return steps


def measure(task, episodes):
    """Return the median steps/s of training and of the simulator alone."""
    run = Trial(load_parameters(f'{task}.yaml', overrides={'algorithm': 'pnac'}))
    try:
        run.episode(0)
        learn, sim = [], []
        for k in range(1, episodes + 1):
            t = time.perf_counter()
            n = run.episode(k)[-1]
            learn.append(n / (time.perf_counter() - t))
            t = time.perf_counter()
            n = _sim_only(run, k)
            sim.append(n / (time.perf_counter() - t))
    finally:
        run.close()
    return statistics.median(learn), statistics.median(sim)


def main(argv=None):
    """Measure every task; print a table (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--episodes-scale', type=float, default=1.0)
    args = parser.parse_args(argv)
    rows = []
    for task, (episodes, target) in TASKS.items():
        learn, sim = measure(task, max(1, int(episodes * args.episodes_scale)))
        rows.append({'task': task, 'steps_per_second': learn, 'sim_steps_per_second': sim,
                     'learner_over_sim': (1.0 / learn - 1.0 / sim) * sim, 'target': target,
                     'meets_target': learn >= target})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f'{"task":<6} {"steps/s":>9} {"sim only":>9} {"learner/sim":>12} {"target":>8}')
    for r in rows:
        print(f'{r["task"]:<6} {r["steps_per_second"]:>9.0f} {r["sim_steps_per_second"]:>9.0f} '
              f'{r["learner_over_sim"]:>12.2f} {r["target"]:>8} '
              f'{"met" if r["meets_target"] else "NOT met"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
