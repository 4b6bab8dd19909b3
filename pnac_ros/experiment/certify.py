"""
A trial's deployment tests in-process (pnac_ros.core.deployment): paired plant episodes.

Pair i of a test runs the candidate (the learner's current gains) and the deployed gains on
the same certification episode: the same reset seed and, with ``certify_noise``, the same
exploration-noise draws (``certification_seed`` / ``certification_rng`` of
pnac_ros.config.seeding, disjoint from every training and evaluation stream; common random
numbers). The pairs are interleaved (candidate, deployed, candidate, ...) as on a robot.
Every test episode is a plant episode and counts in the run's budget; no test episode feeds
the learner (they run gains other than the learner's and would bias its estimate).
After a test: deployed -> the deployed gains are the candidate and the actor's steps grow
back by 1 / ``certify_shrink`` (up to their full length); refused -> the steps shrink by
``certify_shrink``, and when the candidate is worse with confidence (UCB < 0) the learner
restarts from the deployed gains (set_theta).
"""

import numpy as np
from pnac_ros.config.seeding import certification_rng, certification_seed
from pnac_ros.core.deployment import CertifiedDeployment, deployment_plan
from pnac_ros.experiment.evaluate import run_episode

__all__ = ['Certifier', 'run_pairs']


def run_pairs(run, trial, first, pairs, candidate, incumbent):
    """
    Run `pairs` interleaved pairs on certification episodes first, first + 1, ...

    Pair i runs the candidate, then the incumbent, on certification episode first + i
    (module docstring: one reset seed, and with ``certify_noise`` one noise stream, for
    both). ``run`` is a pnac_ros.experiment.trial.Trial; returns (candidate returns,
    incumbent returns, falls).
    """
    p = run.params
    rc, rd, falls = [], [], 0
    for i in range(first, first + pairs):
        seed = certification_seed(p['seed'], trial, i)
        for theta, out in ((candidate, rc), (incumbent, rd)):
            rng = certification_rng(p['seed'], trial, i) if p['certify_noise'] else None
            ret, fell = run_episode(run.env, run.spec, run.policy, theta, seed, rng)
            out.append(float(ret))
            falls += int(fell)
    return rc, rd, falls


class Certifier:
    """The deployment tests of one in-process trial (module docstring)."""

    def __init__(self, params, trial, theta0, budget):
        self.params, self.trial = params, trial
        self.pairs = params['certify_pairs']
        self.plan = deployment_plan(budget, self.pairs, params['certify_every'])
        self.rule = CertifiedDeployment(theta0, params['certify_delta'],
                                        params['certify_margin'],
                                        planned_tests=self.plan.count('test'))
        self.episodes = 0               # certification episode index (pairs run so far)
        self.falls = 0
        self.records = []

    @property
    def deployed(self):
        """Return the deployed gains."""
        return self.rule.deployed

    def test(self, run, at_episode, trained):
        """Test the learner's gains against the deployed ones; return the record or None."""
        candidate = run.agent.theta
        if np.array_equal(candidate, self.rule.deployed):
            return None                 # nothing to test: the learner has not moved
        rc, rd, falls = run_pairs(run, self.trial, self.episodes, self.pairs, candidate,
                                  self.rule.deployed)
        self.falls += falls
        self.episodes += self.pairs
        cert, restarted = self.rule.settle(run.agent, candidate, rc, rd,
                                           self.params['certify_shrink'])
        record = dict(cert.as_dict(), at_episode=at_episode + 2 * self.pairs,
                      training_episodes=trained, candidate_returns=rc, deployed_returns=rd,
                      restarted=restarted)
        self.records.append(record)
        return record
