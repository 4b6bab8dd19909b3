"""
One training trial in-process: simulator, PD policy and the PNAC agent in one loop.

The loop is exactly the lock-step protocol of the ROS graph: observe the state, sample the
action from the current gains, step the simulator, hand the transition to the agent; at the
end of an episode the agent may update the gains (projected for pnac and pnac-e).
"""

import time

import numpy as np
from pnac_ros.config.params import agent_config
from pnac_ros.config.regions import load_safe_region
from pnac_ros.config.seeding import action_rng, episode_seed
from pnac_ros.config.tasks import task_spec
from pnac_ros.core import NACAgent
from pnac_ros.experiment.certify import Certifier
from pnac_ros.experiment.evaluate import evaluate_gains, in_process_env

__all__ = ['Trial', 'run_trial']


class Trial:
    """The objects of one trial, built from validated parameters (see pnac_ros.config.params)."""

    def __init__(self, params, trial=0, agent=True):
        self.params = params
        self.trial = trial
        self.spec = task_spec(params)
        self.region, theta0 = load_safe_region(params['safe_region_file']
                                               or self.spec.safe_region_file)
        if theta0 is None:
            raise ValueError(f'{self.region.source}: safe_region.initial_gains is required')
        if self.region.gain_names != list(self.spec.gain_names):
            raise ValueError(f'{self.region.source}: gains {self.region.gain_names} do not '
                             f'match task {self.spec.name} gains {list(self.spec.gain_names)}')
        self.policy = self.spec.make_policy(params['sigma'])
        self.theta0 = theta0
        # agent=False: the caller brings its own learner (pnac_ros.experiment.param_trial)
        self.agent = NACAgent(self.policy, theta0, self.spec.n_baseline,
                              agent_config(params), self.region.A,
                              self.region.b) if agent else None
        self.env = in_process_env(self.spec)
        self.rng = action_rng(params['seed'], trial)

    def episode(self, k):
        """Run episode k; return (return, fell, gains at its start, any gains outside, steps)."""
        spec, agent, policy, rng = self.spec, self.agent, self.policy, self.rng
        obs, _ = self.env.reset(seed=episode_seed(self.params['seed'], self.trial, k))
        theta = agent.theta
        outside = not self.region.contains(theta)
        agent.begin_episode()
        e, phi = spec.features(obs), spec.baseline_features(obs)
        draw = policy.sampler(theta, rng)       # the same draws as policy.sample
        a = draw(e)
        steps, fell, total = 0, False, 0.0
        while True:
            obs, r, terminated, truncated, info = self.env.step(a)
            steps += 1
            total += r
            if terminated:
                fell = bool(info.get('fell', False))
                agent.observe(phi, e, a, r, done=True)
                break
            e2, phi2 = spec.features(obs), spec.baseline_features(obs)
            if truncated:           # the last state gets no action (see agent.observe)
                agent.observe(phi, e, a, r, phi2, e2, None, done=False)
                break
            a2 = draw(e2)
            if agent.observe(phi, e, a, r, phi2, e2, a2, done=False) is not None:
                outside |= not self.region.contains(agent.theta)   # a mid-episode update
                draw = policy.sampler(agent.theta, rng)
            e, phi, a = e2, phi2, a2
        agent.end_episode()
        return total, fell, theta, outside, steps

    def close(self):
        """Release the simulator."""
        self.env.close()


def run_trial(params, trial, episodes, progress=None, evaluate=None):
    """
    Spend a budget of `episodes` plant episodes; return a JSON-ready record of the trial.

    The budget holds the training episodes and the deployment tests' paired episodes
    (pnac_ros.experiment.certify; ``certify_pairs`` 0: training only, and the deployed
    gains stay the initial ones, as through the graph). ``record['returns']`` are the
    training episodes', ``plant_episodes`` all of them, ``deployments`` one certificate
    per test with the plant episodes used by its end (``at_episode``), ``deployed_gains``
    the gains deployed at the end.
    ``evaluate`` ({'episodes': N, 'at': [k, ...]}) adds ``record['evaluation']``: the mean
    evaluation return (held-out seeds, pnac_ros.experiment.evaluate) of the learner's gains
    after each k training episodes, of its final gains ('final', the last iterate) and of
    the deployed gains ('deployed'), with the training noise ('noise') and without
    ('noise_free'), keyed by str(k), 'final' and 'deployed'.
    """
    run = Trial(params, trial)
    cert = Certifier(params, trial, run.agent.theta, episodes)
    record = {'algorithm': params['algorithm'], 'critic': params['critic'], 'trial': trial,
              'seed': params['seed'],
              'returns': [], 'fell': [], 'outside': [], 'gains': []}
    steps, used, start = 0, 0, time.perf_counter()
    try:
        for slot in cert.plan:
            if slot == 'test':
                if cert.test(run, used, len(record['returns'])) is not None:
                    used += 2 * cert.pairs
                    if progress is not None:
                        progress(2 * cert.pairs)
                continue
            ret, fell, theta, outside, n = run.episode(len(record['returns']))
            steps += n
            used += 1
            record['returns'].append(float(ret))
            record['fell'].append(fell)
            record['outside'].append(outside)
            record['gains'].append(theta.tolist())
            if progress is not None:
                progress(1)
        seconds = time.perf_counter() - start
        final = run.agent.theta
    finally:
        run.close()
    finish_record(record, run.region, final, cert, used, steps, seconds,
                  run.agent.history['status'])
    if evaluate:
        record['evaluation'] = evaluate_record(params, record, evaluate)
    return record


def finish_record(record, region, final, cert, used, steps, seconds, statuses):
    """Add the end of a trial to its record: final and deployed gains, tests, budget."""
    deployed = cert.deployed             # the initial gains until a test passes
    record.update(final_gains=final.tolist(), final_gains_safe=region.contains(final),
                  deployed_gains=deployed.tolist(),
                  deployed_gains_safe=region.contains(deployed),
                  deployments=cert.records, certification_falls=cert.falls,
                  plant_episodes=used, steps=steps, seconds=seconds,
                  steps_per_second=steps / seconds if seconds > 0 else float('nan'),
                  gain_names=list(region.gain_names), statuses=list(statuses))
    record['final_margin'] = float(np.min(region.margins(final)))


def evaluate_record(params, record, evaluate):
    """Evaluate a record's gains after each k in evaluate['at'] episodes, final and deployed."""
    n = len(record['returns'])
    keys = [str(k) for k in evaluate['at'] if 0 < k < n] + ['final', 'deployed']
    iterates = record.get('iterates', record['gains'])   # the learner's gains per episode
    gains = [iterates[int(k)] for k in keys[:-2]]
    gains += [record['final_gains'], record['deployed_gains']]
    out = {}
    for mode, noise in (('noise', True), ('noise_free', False)):
        res = evaluate_gains(params, gains, evaluate['episodes'], noise=noise)
        out[mode] = {k: r['mean'] for k, r in zip(keys, res)}
        out[mode + '_falls'] = {k: r['falls'] for k, r in zip(keys, res)}
    return out
