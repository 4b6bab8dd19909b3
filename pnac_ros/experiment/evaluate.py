"""
Gains judged at fixed values on held-out seeds: the figure a tuner is judged by.

Evaluation episode j resets the simulator with ``evaluation_seed(seed, j)`` and draws its
exploration noise from ``evaluation_rng(seed, j)`` (pnac_ros.config.seeding, re-exported
here): streams that no training or certification episode can share, by construction (the
purpose word of their spawn key; seeding's docstring gives numpy's padding rule and why),
and the same for every trial and every set of gains compared (common random numbers: two
gains differ only in the gains, as long as their episodes last equally long).
``noise=False`` applies the mean action K e (the deployed controller); ``noise=True``
samples a ~ N(K e, sigma^2) as in training.
"""

import numpy as np
from pnac_ros.config.seeding import evaluation_rng, evaluation_seed
from pnac_ros.config.tasks import task_spec
from pnac_ros.sims import make_env

__all__ = ['check_in_process', 'evaluate_gains', 'evaluation_rng', 'evaluation_seed',
           'improvement', 'in_process_env', 'run_counted', 'run_episode']


def run_episode(env, spec, policy, theta, reset_seed, rng):
    """Run one episode of fixed gains theta (mean action when rng is None); (return, fell)."""
    return run_counted(env, spec, policy, theta, reset_seed, rng)[:2]


def run_counted(env, spec, policy, theta, reset_seed, rng):
    """Run one episode as run_episode does; return (return, fell, steps)."""
    obs, _ = env.reset(seed=reset_seed)
    total, steps = 0.0, 0
    while True:
        e = spec.features(obs)
        a = policy.sample(theta, e, rng) if rng is not None else policy.mean(theta, e)
        obs, r, terminated, truncated, info = env.step(a)
        total += r
        steps += 1
        if terminated or truncated:
            return total, bool(terminated and info.get('fell', False)), steps


def in_process_env(spec):
    """Return the simulator of `spec` for a run in this process (refused for a reward topic)."""
    check_in_process(spec)
    return make_env(spec)


def check_in_process(spec):
    """Raise ValueError if the task `spec` cannot run in one process (a reward topic)."""
    if spec.reward_topic:
        raise ValueError(f'{spec.source}: task.reward.topic: the rewards of {spec.name} come '
                         f'from {spec.reward_topic} (a node of yours): a run in one process '
                         '(pnac experiment, held-out evaluation) has none; tune it through '
                         'the ROS graph (pnac bringup --task-file)')


def evaluate_gains(params, gains, episodes, noise=True):
    """
    Return, for each gains vector in `gains`, its returns and falls on `episodes` episodes.

    Result: a list of {'returns': [...], 'falls': int, 'mean': float} in the order given.
    """
    spec = task_spec(params)
    policy = spec.make_policy(params['sigma'])
    thetas = [np.asarray(g, dtype=float) for g in gains]
    out = [{'returns': [], 'falls': 0} for _ in thetas]
    env = in_process_env(spec)
    try:
        for j in range(episodes):
            seed = evaluation_seed(params['seed'], j)
            for theta, res in zip(thetas, out):
                rng = evaluation_rng(params['seed'], j) if noise else None
                ret, fell = run_episode(env, spec, policy, theta, seed, rng)
                res['returns'].append(float(ret))
                res['falls'] += int(fell)
    finally:
        env.close()
    for res in out:
        res['mean'] = float(np.mean(res['returns'])) if res['returns'] else float('nan')
    return out


def improvement(initial, final, reference=None):
    """
    Return the improvement of `final` over `initial` (mean returns, higher is better).

    'relative': (final - initial) / |initial|; 'fraction': (final - initial) /
    (reference - initial), the share of the improvement available up to the reference
    optimum (None without a reference, or when the reference is no better than initial).
    """
    out = {'relative': (final - initial) / abs(initial) if initial else float('nan'),
           'fraction': None}
    if reference is not None and reference > initial:
        out['fraction'] = (final - initial) / (reference - initial)
    return out
