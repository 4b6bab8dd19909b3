"""
The learner node's deployment tests: pnac_ros.core.deployment through the ROS graph.

The learner keeps the *deployed* gains theta_D (CertifiedDeployment; at first the initial
gains) apart from the gains theta it explores with, and follows the plan of the in-process
trial (``deployment_plan`` over the ``episodes`` parameter as the plant budget, when the
node was given it; pnac_ros.experiment.certify): every plant episode the learner answers
counts, test episodes included. Without a known budget a test follows every
``certify_every`` training episodes and test j spends delta / 2^(j + 1). A run too short
for one training episode and one test (episodes < 2 certify_pairs + 1), or certify_pairs
0, runs no test: the deployed gains stay the initial gains (a warning says so).

A test of candidate theta_C (the learner's gains when the test begins) runs
``certify_pairs`` pairs of plant episodes, interleaved candidate, deployed, candidate, ...
by publishing those gains on /pnac/gains for the next episode, tagged ``gains episode=e
certify=1 test=j pair=i candidate=1|0`` (and ``noise=0`` when certify_noise is false: the
controller applies the mean action K e for that episode). On a robot the pairs share no
random numbers: each episode starts from the plant's own reset. The test episodes are not
learned from (they run gains other than the learner's; the TransitionLearner never sees
them); their returns are summed from /pnac/step. Then CertifiedDeployment.decide
(one-sided Student t lower bound at level 1 - delta_j; High Confidence Policy Improvement,
Thomas, Theocharous & Ghavamzadeh, ICML 2015): a deployed candidate becomes theta_D and
the actor's steps grow back by 1 / certify_shrink; a refused one shrinks them by
certify_shrink and, when it is worse with confidence, restarts the learner from theta_D
(as in-process). The result goes out on /pnac/deployment and /pnac/deployment_certificate
(pnac_ros.wire.certificates). A candidate equal to theta_D (the learner has not moved) or
outside the region is not tested, and a test cut short (the learner frozen, rolled back,
or respawned) is abandoned: its remaining episodes train, as do the episodes of a
skipped test (the plant runs its episodes anyway).
"""

import json

import numpy as np
from pnac_ros.core.deployment import CertifiedDeployment, deployment_plan
from pnac_ros.wire import messages, qos
from pnac_ros.wire.certificates import certificate_text, DEPLOYMENT_KIND
from pnac_ros.wire.episodes import EpisodeReturn
from pnac_ros.wire.gains_auth import next_seq
from rclpy.duration import Duration
from std_msgs.msg import Float64MultiArray, String

__all__ = ['GraphDeployment', 'plan_starts']


def plan_starts(budget, pairs, every):
    """Return the first plant episode of every test in deployment_plan(budget, ...)."""
    starts, e = [], 0
    for slot in deployment_plan(budget, pairs, every):
        if slot == 'test':
            starts.append(e)
            e += 2 * pairs
        else:
            e += 1
    return starts


class _Test:
    """One test in progress: its first episode, the candidate and the returns so far."""

    def __init__(self, index, start, pairs, candidate, incumbent):
        self.index, self.start, self.end = index, start, start + 2 * pairs
        self.candidate, self.incumbent = candidate, incumbent
        self.rc, self.rd, self.ret = [], [], EpisodeReturn()

    def gains(self, e):
        """Return (gains, is the candidate) of plant episode e of this test."""
        first = (e - self.start) % 2 == 0
        return (self.candidate if first else self.incumbent), first


class GraphDeployment:
    """The deployed gains, the test in progress and the deployment messages of a learner."""

    def __init__(self, node, theta0, budget):
        p = node.p
        self.node, self.budget = node, budget
        self.pairs, self.every, self.noise = (p['certify_pairs'], p['certify_every'],
                                              p['certify_noise'])
        self.starts = None if budget is None else plan_starts(budget, self.pairs, self.every)
        self.rule = CertifiedDeployment(theta0, p['certify_delta'], p['certify_margin'],
                                        planned_tests=len(self.starts or ()))
        self.certificates, self.active = [], None
        self.skipped = self.abandoned = self.refused = self.published = 0
        self.seq = 0
        self.pub = node.create_publisher(Float64MultiArray, 'pnac/deployment', qos.EVENTS)
        self.certificate_pub = node.create_publisher(String, 'pnac/deployment_certificate',
                                                     qos.EVENTS)

    @property
    def deployed(self):
        """Return the deployed gains theta_D."""
        return self.rule.deployed

    def plan_text(self):
        """Return one line on the planned tests (a warning when none is planned)."""
        cost = 2 * self.pairs
        if self.pairs == 0 or (self.budget is not None and not self.starts):
            why = 'certify_pairs 0' if self.pairs == 0 else (
                f'{self.budget} episodes hold no test ({cost} plant episodes) after a '
                'training episode')
            return False, (f'no deployment test ({why}): the deployed gains stay the initial '
                           'gains; the final gains are not certified')
        if self.budget is None:
            if self.every == 0:
                return False, ('no deployment test: the episode budget is unknown (no episodes '
                               'parameter) and certify_every is 0')
            return True, (f'a deployment test of {self.pairs} pairs after every {self.every} '
                          'training episodes (budget unknown: test j spends delta / 2^(j+1))')
        return True, (f'{len(self.starts)} deployment tests of {self.pairs} pairs, starting at '
                      f'plant episodes {self.starts} of {self.budget} (every plant episode '
                      'counts)')

    def test_at(self, e):
        """Return True if plant episode e is the first of a planned test."""
        if self.starts is not None:
            return e in self.starts
        period = self.every + 2 * self.pairs
        return self.pairs > 0 and self.every > 0 and e >= self.every \
            and (e - self.every) % period == 0

    def gains_for(self, e, theta, label):
        """Return (gains, tag) for plant episode e: a test's gains, else (theta, label)."""
        node = self.node
        if self.active is None and self.test_at(e):
            if np.array_equal(theta, self.rule.deployed):
                self.skipped += 1
                node.get_logger().info(f'deployment test at episode {e} skipped: the gains '
                                       'equal the deployed ones')
            elif not node.region.contains(theta):
                self.skipped += 1
                node.get_logger().warning(f'deployment test at episode {e} skipped: the '
                                          f'candidate {theta.tolist()} is outside the region')
            else:
                self.active = _Test(self.rule.tests, e, self.pairs, np.array(theta),
                                    self.rule.deployed)
                node.get_logger().info(f'deployment test {self.rule.tests}: episodes {e}..'
                                       f'{e + 2 * self.pairs - 1}, candidate {theta.tolist()}'
                                       f' against deployed {self.rule.deployed.tolist()}')
        test = self.active
        if test is None or not test.start <= e < test.end:
            return theta, label
        gains, first = test.gains(e)
        fields = {'episode': e, 'certify': 1, 'test': test.index,
                  'pair': (e - test.start) // 2, 'candidate': int(first)}
        if not self.noise:
            fields['noise'] = 0
        return gains, messages.tag('gains', **fields)

    def owns(self, rec):
        """Return True if the step record belongs to the test in progress."""
        return self.active is not None and self.active.start <= rec.episode < self.active.end

    def abandon(self, why):
        """Drop the test in progress (its remaining episodes train)."""
        if self.active is not None:
            self.abandoned += 1
            self.node.get_logger().warning(f'deployment test {self.active.index} abandoned: '
                                           f'{why}')
            self.active = None

    def observe(self, rec):
        """Account a test episode's step record; return True when the test was decided."""
        test = self.active
        ret = test.ret.add(rec)
        if not rec.final:
            return False
        k = rec.episode - test.start
        if ret is None or k != len(test.rc) + len(test.rd):
            self.abandon(f'episode {rec.episode} incomplete or out of order')
            return False
        (test.rc if k % 2 == 0 else test.rd).append(float(ret))
        if len(test.rd) < self.pairs:
            return False
        self._decide(test, rec.episode + 1)
        return True

    def _decide(self, test, at_episode):
        node, self.active = self.node, None
        cert, restarted = self.rule.settle(node.agent, test.candidate, test.rc, test.rd,
                                           node.p['certify_shrink'])
        if node.p['checkpoint_file']:   # the verdict saved before it goes out: a respawned
            node.save(at_episode)       # learner never decides (or numbers) this test again
        self.announce(dict(cert.as_dict(), at_episode=at_episode,
                           training_episodes=int(node.agent.episode),
                           candidate_returns=test.rc, deployed_returns=test.rd,
                           restarted=restarted, noise=bool(self.noise)))

    def announce(self, record):
        """Log a decided test, publish theta_D and its certificate, keep the record."""
        c = record
        self.node.get_logger().info(
            f'deployment test {c["test"]}: mean difference {c["mean_difference"]:.6g}, '
            f'lower bound {c["lower_bound"]:.6g} at delta {c["delta"]:.3g} ({c["method"]}, '
            f'{c["episodes"]} pairs): {"DEPLOYED" if c["deployed"] else "not deployed"}'
            + ('; the learner restarts from the deployed gains' if c['restarted'] else ''))
        record = dict(record, deployed_gains=self.rule.deployed.tolist())
        record['seq'] = self.publish({'test': c['test'], 'deployed': int(c['deployed']),
                                      'episode': c['at_episode']})
        self.certificates.append(record)
        if record['seq']:
            self.certificate_pub.publish(String(data=certificate_text(record, self.node.key)))

    def publish(self, fields=None):
        """Publish theta_D on /pnac/deployment (tag fields after ``tests=T``); return seq."""
        theta = self.rule.deployed
        if not self.node.region.contains(theta):        # never: candidates are checked
            self.refused += 1
            self.node.get_logger().error(f'refused to publish deployed gains outside the '
                                         f'safe region: {theta.tolist()}')
            return 0
        self.seq = next_seq(self.seq)
        label = messages.tag(DEPLOYMENT_KIND, tests=self.rule.tests, **(fields or {}))
        label = f'{label} seq={self.seq}'
        if self.node.key is not None:
            label = self.node.key.sign(label, theta)
        self.pub.publish(messages.array_message(theta, label))
        self.published += 1
        return self.seq

    def state(self):
        """Return the checkpoint entries: theta_D, the initial gains, tests, certificates."""
        return dict(self.rule.state_dict(), certificates=json.dumps(self.certificates))

    def restore(self, state):
        """Resume theta_D, the test count and the certificates from a checkpoint's entries."""
        self.rule.load_state_dict(state)
        self.certificates = json.loads(str(state.get('certificates', '[]')))

    def values(self):
        """Return the diagnostics of the deployment."""
        last = self.certificates[-1] if self.certificates else None
        return {'deployed gains': self.rule.deployed.tolist(),
                'deployment tests': self.rule.tests,
                'deployments': sum(bool(c['deployed']) for c in self.certificates),
                'deployment test running': 'no' if self.active is None else
                f'{self.active.index} (episodes {self.active.start}..{self.active.end - 1})',
                'deployment tests skipped': self.skipped,
                'deployment tests abandoned': self.abandoned,
                'last lower bound': last['lower_bound'] if last else float('nan')}

    def flush(self, seconds):
        """Wait (bounded) until every reader has the deployment messages."""
        for pub in (self.pub, self.certificate_pub):
            pub.wait_for_all_acked(Duration(seconds=seconds))
