"""
The learner node's parameter-space side (algorithm pnac-ps): every plant episode runs fixed gains.

The gains of each plant episode come from pnac_ros.core.param_schedule, as in-process and in
the parameter tuner: the symmetric pairs mu +- s eps of pnac_ros.core.param_space (both
inside the safe region) and the deployment tests planned over the ``episodes`` budget.
They go out tagged ``noise=0``, so the controller applies the mean action K e: the
exploration is in the gains, not in the commands. When episode e's final state arrives the
learner tells the schedule its return (summed from /pnac/step by
pnac_ros.wire.episodes.EpisodeReturn) and publishes the gains of episode e + 1. An episode
is told only when it is the one those gains were published for, it was heard whole, it
did not begin before them, and every step's action (as the simulator reports it on
/pnac/step) is clamp(K e) of those gains at the state before it; otherwise (a learner that
joined in its middle, a resume that came late, gains refused, learning frozen, a step that
ran other gains) it is not told and the schedule asks its gains again (after a freeze or a
roll-back: a fresh pair). In lock-step the simulator starts episode e + 1 only once the
controller applied its gains; in real time its first steps may still run the gains
before, so `pnac bringup` runs pnac-ps in lock-step only, and a graph started by hand in
real time (or a controller that applies other gains) has such episodes refused by the
action check, not learnt from. A test
episode carries GraphDeployment's tag fields (``certify=1 test=j pair=i candidate=0|1``);
a decided test is checkpointed, then goes out on /pnac/deployment and
/pnac/deployment_certificate through the node's GraphDeployment, whose rule is the
schedule's. Once the plan is spent the plant runs the deployed gains (tag ``deployed=1``).
The checkpoint keeps the schedule whole (``search``, JSON): a resumed learner publishes the
very gains it had asked for.
"""

import json

import numpy as np
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.search_params import make_learner
from pnac_ros.config.seeding import action_rng
from pnac_ros.core.param_schedule import ParamSchedule
from pnac_ros.wire import messages
from pnac_ros.wire.episodes import EpisodeReturn

__all__ = ['SearchStream']


class SearchStream:
    """The pnac-ps schedule of a learner node and the episodes it was told (docstring)."""

    def __init__(self, node, theta0):
        p, self.node = node.p, node
        budget = node.deployment.budget
        if budget is None:
            raise ConfigError(f'{node.get_name()}: algorithm pnac-ps needs the episodes '
                              'parameter: its pairs and deployment tests are planned over '
                              'the budget of plant episodes')
        self.learner = make_learner(p, node.region, theta0)
        self.schedule = ParamSchedule(
            self.learner, theta0, budget, action_rng(p['seed'], p['trial']),
            pairs=p['certify_pairs'], every=p['certify_every'], delta=p['certify_delta'],
            margin=p['certify_margin'], shrink=p['certify_shrink'])
        node.deployment.rule = self.schedule.rule      # its messages, state and values
        self.ret, self.episode = EpisodeReturn(), None
        self.policy, self.sent = node.spec.make_policy(1.0), None     # gains of self.episode
        self.prev, self.mismatch = None, None   # (episode, step, obs) before; a step not K e
        self.told = self.untold = 0
        self.last_return = float('nan')

    # -- the interface the learner node and its operator use (NACAgent's, for a stream) --
    @property
    def theta(self):
        """Return the search's mean (the gains a freeze or a roll-back keeps)."""
        return self.learner.theta

    def abort(self):
        """Drop the pair and the test under way (the learner was frozen or rolled back)."""
        self.schedule.abort()
        self.episode = None

    def state_dict(self):
        """Return the checkpoint entry: the schedule as JSON."""
        return {'search': json.dumps(self.schedule.state_dict())}

    def load_state_dict(self, state):
        """Restore state_dict()'s output (ValueError when it does not fit)."""
        try:
            self.schedule.load_state_dict(json.loads(str(state['search'])))
        except (KeyError, TypeError, json.JSONDecodeError) as exc:
            raise ValueError(f'no pnac-ps schedule in it ({exc!r})') from None

    def describe(self):
        """Return a line on the schedule's progress (the resume's log)."""
        return (f'{self.schedule.episodes} episodes told, mean {self.theta.tolist()}, '
                f'slot {self.schedule.slot} of {len(self.schedule.plan)}')

    # -- episodes ---------------------------------------------------------------------
    def gains(self, episode, **fields):
        """Return (theta, tag) of plant episode `episode` (noise-free; module docstring)."""
        asked = self.schedule.ask()
        self.episode, self.mismatch = episode, None
        if asked is None:
            self.sent = self.schedule.deployed
            return self.sent, messages.tag('gains', episode=episode, **fields,
                                           deployed=1, noise=0)
        theta, _ = asked
        self.sent = np.array(theta)
        test = self.schedule.test_position()
        if test is not None:
            fields.update(certify=1, test=test[0], pair=test[1], candidate=int(test[2]))
        return theta, messages.tag('gains', episode=episode, **fields, noise=0)

    def take(self, rec):
        """Account a state; at an episode's end tell its return and publish the next gains."""
        ret = self.ret.add(rec)
        self._check_action(rec)
        if not rec.final or (self.episode is not None and rec.episode < self.episode):
            return      # (an episode already answered: its final state sent again)
        node = self.node
        if ret is None or rec.episode != self.episode or self.mismatch is not None:
            self.untold += 1
            why = ('not heard from its first state' if ret is None else
                   f'the gains were published for episode {self.episode}'
                   if rec.episode != self.episode else self.mismatch)
            node.get_logger().warning(f'episode {rec.episode}: not told to the search '
                                      f'({why}); its gains are asked again')
        elif self.schedule.ask() is not None:
            self._tell(rec.episode, ret)
        theta, label = self.gains(rec.episode + 1)
        if node.p['checkpoint_file']:           # saved before the gains go out
            node.save(rec.episode + 1)
        node.publish_gains(label, theta)

    def _check_action(self, rec):
        """Note the first step of this episode not to count: a state lost, or not K e."""
        prev = self.prev
        if prev is not None and prev[:2] == (rec.episode, rec.step):
            return                      # published again: checked once
        self.prev = (rec.episode, rec.step, rec.obs)
        if (rec.episode != self.episode or self.sent is None or not rec.has_action
                or self.mismatch is not None):
            return
        if prev is None or prev[:2] != (rec.episode, rec.step - 1):
            self.mismatch = f'the state before step {rec.step} was not heard'
            return
        pol = self.policy
        expected = pol.clip(pol.mean(self.sent, self.node.spec.features(prev[2])))
        if not np.allclose(rec.action, expected, rtol=1e-9, atol=1e-9):
            self.mismatch = (f'step {rec.step} ran an action other than clamp(K e) of its '
                             'gains')

    def unsent(self):
        """Forget the episode of the gains asked last: they were refused, none runs them."""
        self.episode = None

    def started_before(self, recs):
        """After a resume: if the resumed episode began before its gains, it is not told."""
        if self.episode is not None and any(r.episode >= self.episode for r in recs):
            self.episode = None

    def _tell(self, episode, ret):
        _, kind = self.schedule.ask()
        cert = self.schedule.tell(ret)
        self.told, self.last_return = self.told + 1, float(ret)
        self.node.get_logger().info(f'episode {episode} ({kind}): return {ret:.6g}, mean '
                                    f'{self.theta.tolist()}')
        if cert is not None:
            if self.node.p['checkpoint_file']:  # the verdict saved before it goes out: a
                self.node.save(episode + 1)     # respawn never decides this test again
            self.node.deployment.announce(dict(cert, at_episode=episode + 1,
                                               training_episodes=self.schedule.trained,
                                               noise=False))

    def values(self):
        """Return the search's diagnostics."""
        theta = self.theta
        return {'episodes told': self.told, 'episodes not told': self.untold,
                'search statuses': ', '.join(self.schedule.statuses[-3:]) or '-',
                'gains': theta.tolist(),
                'margin': float(np.min(self.node.region.margins(theta))),
                'return': self.last_return}
