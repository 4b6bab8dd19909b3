"""
The controller node: the Gaussian PD policy a ~ N(K e(s), sigma^2) and the safety gate.

For every non-final state on /pnac/step it draws one action from action_rng(seed, trial)
with the gains it applies now, clamped to the task's action (effort) limits, and publishes
it on /pnac/command, tagged with the state's episode and step (no draw for a terminated or
truncated state: the order of draws is that of trial.py). The gate checks every
/pnac/gains message against the safe region loaded from the same configuration: a message
of the wrong length, with non-finite values or (gate on) outside A theta <= b is never
applied; the last safe gains stay, the rejection is logged and reported at ERROR. After
each gains message, and at startup, the gains applied now go out on /pnac/applied_gains
(tagged like the message they answer). Only ``gate: false`` turns the region check off
(needed for nac), and the node says so. Gains tagged ``noise=0`` (a learner's noise-free
deployment test episode, pnac_ros.nodes.deployment) are applied with the mean action
a = clamp(K e(s)) and no draw until the next gains message is applied.

Faults. Gains arriving faster than ``max_gains_rate`` per second are rejected like unsafe
ones. A state with a non-finite value is answered with ``safe_command`` instead of a
policy draw; when no valid state arrived for ``state_timeout`` seconds (wall clock) in the
middle of an episode, the node publishes ``safe_command`` (tag ``command safe=1``) every
control period until valid states return; both are reported at ERROR. Between episodes
(after a final state, before the next step 0) no command is due and none is sent. While
no /pnac/gains publisher is matched (the learner is down) the last safe gains stay and the
status is WARN, STALE after ``learner_timeout`` seconds.
"""

from array import array
import sys
import time

import numpy as np
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.run_config import load_region
from pnac_ros.config.seeding import action_rng
from pnac_ros.nodes.applied_record import open_record
from pnac_ros.nodes.at_stop import at_stop
from pnac_ros.nodes.controller_status import controller_values, diagnose
from pnac_ros.nodes.delivery import wait_delivered
from pnac_ros.nodes.diagnostics import Reporter
from pnac_ros.nodes.gate import GainsGate, node_key
from pnac_ros.nodes.loop_guard import LoopGuard
from pnac_ros.nodes.parameters import declare_parameters, use_sim_time_by_default
from pnac_ros.nodes.readers_wait import ReadersWait
from pnac_ros.nodes.runner import GraphNode, run_node
from pnac_ros.wire import messages, qos
from pnac_ros.wire.gains_auth import split_mac
from pnac_ros.wire.loop_auth import sign_array
from pnac_ros.wire.serialized import array_from_bytes, SerializedStepDecoder
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['ControllerNode', 'main']


class ControllerNode(GraphNode):
    """Apply the PD policy with exploration; gate the learner's gains by the safe region."""

    ROLE = 'controller'
    FINAL_ACK_SECONDS = 5.0     # the final safe command's delivery at the stop (bounded)

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        self.p = p = declare_parameters(self, self.ROLE, self._on_parameter)
        self.apply_scheduling(p)
        use_sim_time_by_default(self)
        self.spec, self.region, self.theta = load_region(p)
        self.draw = self.draw_for = None    # policy.sampler of self.theta (see _on_step)
        self.mean_action = False            # the applied gains were tagged noise=0
        self.policy = self.spec.make_policy(p['sigma'])     # its draws clamped to the limits
        self.rng = action_rng(p['seed'], p['trial'])
        self.decoder = SerializedStepDecoder(self.spec.n_actions, p['fast_cdr'])
        self.command_msg = messages.array_message(np.zeros(self.spec.n_actions))
        self.safe = self._safe_command(p['safe_command'])
        key = node_key(self, 'any node can set the gains and feed it states', self.spec,
                       self.region)
        self.gate = GainsGate(self.region, self.policy.n_params, p['gate'], key,
                              p['max_gains_rate'])
        self.guard = LoopGuard(self, key)
        self.record = open_record(self, key)    # the state_file: nodes.applied_record
        self.safe_commands, self.fallback, self.foreign, self.fallback_kind = 0, '', 0, ''
        self.last_state = self.learner_seen = time.monotonic()
        self.armed = False          # by a non-final state; a final one disarms the watch
        self.received = self.rejected = self.recent_rejections = self.draws = 0
        self.episode, self.last_rejection, self.bad_steps, self.answered = 0, '', 0, None
        self.command_pub = self.create_publisher(Float64MultiArray, 'pnac/command',
                                                 qos.COMMAND)
        self.readers = ReadersWait(self, self.command_pub, self._on_step)
        # A joint task's plant takes its efforts on its own topic, in its own joint order.
        self.plant_pub, self.plant_msg = None, None
        if self.spec.command_topic != 'pnac/command':
            self.plant_pub = self.create_publisher(Float64MultiArray, self.spec.command_topic,
                                                   qos.COMMAND)
        self.applied_pub = self.create_publisher(Float64MultiArray, 'pnac/applied_gains',
                                                 qos.APPLIED)
        self.region_pub = self.create_publisher(Float64MultiArray, 'pnac/safe_region',
                                                qos.LATCHED)
        # raw: the records are read from their bytes (wire.serialized)
        self.create_subscription(JointState, 'pnac/step', self._on_step, qos.STEP, raw=True)
        self.gains_sub = self.create_subscription(Float64MultiArray, 'pnac/gains',
                                                  self._on_gains_bytes, qos.GAINS_IN,
                                                  raw=True)
        self.create_timer(self.spec.dt, self._watch_state,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.reporter = Reporter(self, self._diagnose, p['diagnostics_period'], p['task'])
        self.region_pub.publish(messages.region_message(self.region))
        self._publish_applied('applied')
        if p['gate']:
            self.get_logger().info(f'safety gate on: {self.region.source}, '
                                   f'{len(self.region.b)} rows')
        else:
            self.get_logger().warning('safety gate OFF (gate: false): gains outside the safe '
                                      'region will be applied')

    def _on_parameter(self, name, value):
        if name == 'diagnostics_period':
            self.reporter.set_period(value)

    def _safe_command(self, values):
        n = self.spec.n_actions
        if len(values) not in (1, n):
            raise ConfigError(f'controller: safe_command: {len(values)} values; the task '
                              f'{self.p["task"]} has {n} actions (give 1 or {n})')
        safe, pol = np.resize(np.array(values, dtype=float), n), self.policy
        if not np.array_equal(pol.clip(safe), safe):
            raise ConfigError(f'controller: safe_command {safe.tolist()} is outside the task '
                              f'{self.p["task"]} action limits {pol.low.tolist()} .. '
                              f'{pol.high.tolist()}')
        return safe

    def _on_gains_bytes(self, data):
        """Take a /pnac/gains message from its bytes: values viewed, not copied, until checked."""
        try:
            label, values = array_from_bytes(data, self.p['fast_cdr'])
        except ValueError as exc:
            self.received += 1
            self.rejected += 1
            self.foreign += self.gate.key is not None
            self.log_throttled('error', f'rejected a /pnac/gains message: {exc}', 1.0,
                               key='foreign')
            return
        self._take_gains(label, values)

    def _on_gains(self, msg):
        """Take a /pnac/gains message object (in-process callers and tests)."""
        self._take_gains(messages.label_of(msg), msg.data)

    def _take_gains(self, label, values):
        self.received += 1
        verdict, theta = self.gate.check(values, label)
        fields = messages.parse_label(label)[1]
        if verdict.again:
            pass                        # the gains applied now: answered, nothing changes
        elif not verdict.reason:
            self.theta, self.mean_action = theta, fields.get('noise', 1) == 0
            self.gate.applied(verdict, label)
            if self.record is not None:
                self.record.update(label, theta)
            if not self.p['gate'] and not self.region.contains(theta):
                self.get_logger().warning(f'gate off: applying gains outside the safe '
                                          f'region {theta.tolist()}')
        else:
            self.rejected += 1
            self.recent_rejections += 1
            self.foreign += verdict.foreign
            more = ' (the first 30)' if len(values) > 30 else ''
            self.last_rejection = (f'rejected gains {[float(v) for v in values[:30]]}{more}: '
                                   f'{verdict.reason}')
            # Foreign messages and those over the rate limit come as floods: logged at most
            # once a second each (a logger call costs ~0.3 ms: nodes.throttle).
            message = f'{self.last_rejection}; keeping {self.theta.tolist()}'
            if verdict.foreign or verdict.flood:
                self.log_throttled('error', message, 1.0,
                                   key='foreign' if verdict.foreign else 'rate')
            else:
                self.get_logger().error(message)
            if verdict.foreign:
                return                  # not answered: a flood must not flood applied_gains
            self.reporter.report('ERROR', self.last_rejection, self._values())
        answer = {k: fields[k] for k in ('episode', 'resumed') if k in fields}
        self._publish_applied(messages.tag('applied', **answer, seq=self.gate.last_seq))

    def _publish_applied(self, label):
        """Publish the gains applied now on /pnac/applied_gains (signed with a key)."""
        self.applied_pub.publish(sign_array(self.gate.key, messages.array_message(self.theta,
                                                                                  label)))

    def _on_step(self, msg):
        try:
            rec = self.decoder.decode(msg)
        except ValueError as exc:
            self.bad_steps += 1
            self.log_throttled('error', str(exc), 5.0)
            return
        if not self.guard.state(self.decoder.frame_id, self.decoder.values, rec.episode,
                                rec.step):
            return
        self.episode = rec.episode
        if rec.final:                       # between episodes no command is due
            self.armed, self.fallback = False, ''
            return
        if (rec.episode, rec.step) == self.answered:    # the latest draw's state again
            self._send(self.command_msg)
            return
        if not self.readers.ready(msg):     # the first command: every reader matched
            return
        label = messages.tag('command', episode=rec.episode, step=rec.step)
        if not (np.isfinite(rec.obs).all() and np.isfinite(rec.action).all()):
            self._fall_back(f'non-finite state at episode {rec.episode} step {rec.step}',
                            label)
            return
        self.last_state, self.fallback, self.armed = time.monotonic(), '', True
        try:
            a = self._draw(rec)
        except Exception as exc:    # noqa: B902 - any fault: the plant gets the safe command
            self._fall_back(f'no command for episode {rec.episode} step {rec.step}: '
                            f'{type(exc).__name__}: {exc}', label, kind='command failed')
            raise                   # and the callback guard logs the traceback (runner)
        self.draws += 1
        self.answered = (rec.episode, rec.step)
        self._send(messages.array_message(a, label, self.command_msg))

    def _draw(self, rec):
        """Return the action for state `rec` at the gains applied now (sampler per gains)."""
        if self.draw_for is not self.theta:     # new gains: a sampler for them (same draws)
            self.draw, self.draw_for = self.policy.sampler(self.theta, self.rng), self.theta
            if self.mean_action:                # noise-free: clamp(K e), no draw from the rng
                self.draw = lambda e, K=self.theta, pol=self.policy: pol.clip(pol.mean(K, e))
        return self.draw(self.spec.features(rec.obs))

    def _send(self, msg):
        """
        Publish a command on /pnac/command and, for a joint task, on the plant's topic.

        With authentication on, each is signed over the values it carries (wire.loop_auth).
        """
        key = self.gate.key
        self.command_pub.publish(sign_array(key, msg))
        if self.plant_pub is not None:
            self.plant_msg = messages.array_message(
                self.spec.command_data(np.frombuffer(msg.data, dtype=float)
                                       if isinstance(msg.data, array) else msg.data),
                split_mac(msg.layout.dim[0].label)[0], self.plant_msg)
            self.plant_pub.publish(sign_array(key, self.plant_msg))

    def _fall_back(self, why, label, kind=None):
        """
        Publish the safe command (tagged `label`) and report `why` at ERROR.

        Logged and reported when the fallback starts or its `kind` (default: `why`)
        changes, not every control period while it lasts (a log call costs ~0.3 ms:
        nodes.throttle); the periodic diagnostics show the latest `why`.
        """
        self._send(messages.array_message(self.safe, label))
        self.safe_commands += 1
        kind = why if kind is None else kind
        started = not self.fallback or self.fallback_kind != kind
        self.fallback, self.fallback_kind = why, kind
        if started:
            self.get_logger().error(f'{why}: safe command {self.safe.tolist()}')
            self.reporter.report()

    def _watch_state(self):
        now = time.monotonic()
        if self.gains_sub.get_publisher_count():
            self.learner_seen = now
        if self.armed and now - self.last_state > self.p['state_timeout']:
            self._fall_back(f'no valid state for {now - self.last_state:.2f} s (state_timeout '
                            f'{self.p["state_timeout"]:g} s)', messages.tag('command', safe=1),
                            kind='no valid state')

    def _values(self):
        return controller_values(self)

    def _diagnose(self):
        return diagnose(self)

    def destroy_node(self):
        """Publish the safe command as the last act (the plant is held), then destroy."""
        def final_command():
            self._send(messages.array_message(self.safe, messages.tag('command', safe=1,
                                                                      final=1)))
            self.get_logger().info(f'stopping: safe command {self.safe.tolist()} sent')
            # Delivered, bounded: 5 s in all, the command first (a loaded machine stalled
            # for seconds, and a stress run's probe never got it within the former 1 s).
            wait_delivered((self.command_pub, self.plant_pub, self.applied_pub),
                           self.FINAL_ACK_SECONDS)
        at_stop(self, 'the final safe command', final_command)
        if self.record is not None and not self.record.close():
            self.get_logger().error(f'state_file {self.p["state_file"]}: not written within '
                                    '5 s at the stop')
        super().destroy_node()


def main(args=None):
    """Run the controller node (console script `controller`)."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
