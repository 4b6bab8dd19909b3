"""
Operator commands on the learner: freeze, resume and roll back (std_srvs/Trigger services).

- ``learner/freeze``: stop learning now (the episode in progress is not learned from); the
  gains in effect stay and answer every episode end as before.
- ``learner/resume``: learn again, from the next episode that starts, from the gains in
  effect.
- ``learner/rollback_initial`` / ``learner/rollback_best``: publish the initial gains, or the
  gains with the best mean training return so far (over the complete episodes run with
  them, exploration noise included: not a held-out evaluation), at once; learning stays
  frozen until ``resume``. The gains carry the tag field ``rollback=1`` and pass the
  controller's gate like any other gains.

Every action, and every refusal, goes out on /pnac/operator (std_msgs/String, reliable,
transient local, the last 100 kept) and is recorded in the bag.
"""

import numpy as np
from pnac_ros.wire import qos
from pnac_ros.wire.episodes import EpisodeReturn
from pnac_ros.wire.messages import tag
from std_msgs.msg import String
from std_srvs.srv import Trigger

__all__ = ['Operator']


class Operator:
    """The learner's operator interface: services, the returns per gains, the event log."""

    def __init__(self, node):
        self.node, self.frozen = node, False
        self.events = node.create_publisher(String, 'pnac/operator', qos.EVENTS)
        for name, act in (('freeze', self._freeze), ('resume', self._resume),
                          ('rollback_initial', self._rollback_initial),
                          ('rollback_best', self._rollback_best)):
            node.create_service(Trigger, f'{node.get_name()}/{name}',
                                lambda request, response, act=act: self._serve(act, response))
        self.returns = {}               # gains (tuple) -> returns of the episodes run with them
        self._episode, self._gains = EpisodeReturn(), None     # the episode in progress
        self.actions = 0

    def observe(self, rec, theta):
        """Account one step record, run with gains theta, to those gains' returns."""
        if not rec.has_action:
            self._gains = tuple(np.asarray(theta, dtype=float).tolist())
        ret = self._episode.add(rec)
        if ret is not None:
            self.returns.setdefault(self._gains, []).append(ret)

    def best(self):
        """Return (gains, mean return, episodes) of the best gains so far, or None."""
        if not self.returns:
            return None
        gains, rets = max(self.returns.items(), key=lambda kv: np.mean(kv[1]))
        return np.array(gains), float(np.mean(rets)), len(rets)

    def _serve(self, act, response):
        ok, message = act()
        response.success, response.message = ok, message
        self.actions += ok
        self.events.publish(String(data=message if ok else f'refused: {message}'))
        if ok:              # (rclpy: one severity per logging call site)
            self.node.get_logger().info(f'operator: {message}')
        else:
            self.node.get_logger().warning(f'operator: refused: {message}')
        return response

    def gains_in_effect(self):
        """Return the gains the learner published last (its initial gains before any)."""
        last = self.node.writer.last
        return (last if last is not None else self.node.theta0).tolist()

    def _freeze(self):
        if self.frozen:
            return False, 'learning is already frozen'
        self.frozen = True
        if self.node.stream is not None:        # the episode in progress is not learned
            self.node.stream.abort()
        return True, f'freeze: learning frozen, gains {self.gains_in_effect()}'

    def _resume(self):
        if not self.frozen:
            return False, 'learning is not frozen'
        self.frozen = False
        return True, (f'resume: learning from the next episode, from gains '
                      f'{self.gains_in_effect()}')

    def _rollback_initial(self):
        return self._rollback(self.node.theta0, 'initial gains')

    def _rollback_best(self):
        best = self.best()
        if best is None:
            return False, 'no complete episode yet: no best gains'
        gains, mean, n = best
        return self._rollback(gains, f'best gains (mean return {mean:.4f} over {n} '
                                     'episodes)')

    def _rollback(self, theta, what):
        node = self.node
        if node.agent is None:
            return False, f'no roll-back to the {what}: the learner has not started'
        if not node.region.contains(theta):
            return False, f'no roll-back to the {what}: they are outside the safe region'
        node.stream.abort()
        node.agent.set_theta(theta)
        node.publish_gains(tag('gains', rollback=1))
        self.frozen = True
        return True, f'rollback: {what} {np.asarray(theta).tolist()}; learning frozen'
