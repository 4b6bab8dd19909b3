"""
Operator commands on the learner: freeze, resume and roll back (std_srvs/Trigger services).

- ``learner/freeze``: stop learning now (the episode in progress is not learned from); the
  gains in effect stay and answer every episode end as before.
- ``learner/resume``: learn again, from the next episode that starts, from the gains in
  effect.
- ``learner/rollback_initial`` / ``learner/rollback_best``: publish the initial gains, or the
  *deployed* gains theta_D (the last candidate certified never worse by a deployment test,
  pnac_ros.nodes.deployment; the initial gains until one is; kept in the checkpoint, so a
  respawned learner rolls back to the same gains), at once; learning stays frozen until
  ``resume``. A deployment test in progress is abandoned. The gains carry the tag field
  ``rollback=1`` and pass the controller's gate like any other gains.

Every action, and every refusal, goes out on /pnac/operator (std_msgs/String, reliable,
transient local, the last 100 kept) and is recorded in the bag. With authentication on
(the learner's ``gains_key_file``) the services refuse every call: an action comes as a
signed request on /pnac/operator_request (pnac_ros.wire.operator_requests; `pnac operator
ACTION --run DIR`), taken only if its code verifies, it is newer than the last one and
fresh; a request that is not signed is counted, logged (at most once a second), not
answered.
"""

import time

import numpy as np
from pnac_ros.wire import qos
from pnac_ros.wire.messages import label_of, tag
from pnac_ros.wire.operator_requests import ACTIONS, read_request
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

__all__ = ['Operator']


class Operator:
    """The learner's operator interface: services and the event log."""

    def __init__(self, node):
        self.node, self.frozen, self.key = node, False, node.key
        self.events = node.create_publisher(String, 'pnac/operator', qos.EVENTS)
        self.acts = {'freeze': self._freeze, 'resume': self._resume,
                     'rollback_initial': self._rollback_initial,
                     'rollback_best': self._rollback_best}
        for name in ACTIONS:
            node.create_service(Trigger, f'{node.get_name()}/{name}',
                                lambda request, response, name=name:
                                self._serve(name, response))
        self.actions = self.last_request = self.foreign_requests = 0
        if self.key is not None:
            node.create_subscription(Float64MultiArray, 'pnac/operator_request',
                                     self._on_request, qos.REQUESTS)

    def _serve(self, name, response):
        if self.key is not None:
            ok, message = False, (f'{name}: authentication is on, a service call cannot be '
                                  f'authenticated: `pnac operator {name} --run DIR` (or '
                                  '--key FILE --binding TEXT)')
        else:
            ok, message = self._act(name)
        response.success, response.message = ok, message
        return response

    def _on_request(self, msg):
        label = label_of(msg)
        name, seq, why = read_request(self.key, label, msg.data, self.last_request,
                                      time.time_ns())
        if not name:
            self.foreign_requests += 1
            self.node.log_throttled('error', f'operator request refused: {why}', 1.0,
                                    key='operator request')
            if 'authenticated' not in why:      # a valid code: the sender hears why
                self._publish(False, f'request seq={seq}: {why}', f' (request seq={seq})')
            return
        self.last_request = seq
        self._act(name, f' (request seq={seq})')

    def _act(self, name, suffix=''):
        ok, message = self.acts[name]()
        self.actions += ok
        self._publish(ok, message, suffix)
        return ok, message

    def _publish(self, ok, message, suffix):
        self.events.publish(String(data=(message if ok else f'refused: {message}') + suffix))
        if ok:              # (rclpy: one severity per logging call site)
            self.node.get_logger().info(f'operator: {message}{suffix}')
        else:
            self.node.get_logger().warning(f'operator: refused: {message}{suffix}')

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
        deployment = self.node.deployment
        certificates = [c for c in deployment.certificates if c['deployed']]
        why = (f'certified by test {certificates[-1]["test"]}, lower bound '
               f'{certificates[-1]["lower_bound"]:.6g}' if certificates else
               'no candidate certified yet: the initial gains')
        return self._rollback(deployment.deployed, f'deployed gains ({why};'
                                                   f' {deployment.rule.tests} tests)')

    def _rollback(self, theta, what):
        node = self.node
        if node.agent is None:
            return False, f'no roll-back to the {what}: the learner has not started'
        if not node.region.contains(theta):
            return False, f'no roll-back to the {what}: they are outside the safe region'
        node.stream.abort()
        node.deployment.abandon('roll-back')
        node.agent.set_theta(theta)     # (pnac-ps: its mean, projected into its band)
        node.publish_gains(tag('gains', rollback=1), np.array(theta, dtype=float))
        self.frozen = True
        return True, f'rollback: {what} {np.asarray(theta).tolist()}; learning frozen'
