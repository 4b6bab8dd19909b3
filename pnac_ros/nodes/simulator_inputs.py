"""
The simulator's inputs: commands, the controller's answers, the hold and a reference.

A command of the wrong length is ignored before anything else is done with it. With
authentication on (pnac_ros.nodes.loop_guard) a command or an answer is taken only if its
code verifies under the run's key; in real time a command older than the one applied now
is ignored too (a replay).
"""

import numpy as np
from pnac_ros.wire import messages
from pnac_ros.wire.serialized import array_from_bytes

__all__ = ['SimulatorInputs']


class SimulatorInputs:
    """Mixin of SimulatorNode: its subscription callbacks (its state is the node's)."""

    def _on_command(self, data):
        """Apply a command (read from its serialized bytes: wire.serialized)."""
        try:
            label, values = array_from_bytes(data, self.p['fast_cdr'])
        except ValueError as exc:
            self.log_throttled('error', f'ignoring a command: {exc}', 5.0)
            self.stray += 1
            return
        if len(values) != self.spec.n_actions:      # before any copy or code
            self.stray += 1
            self.log_throttled('error', f'ignoring a command of {len(values)} values (the '
                               f'task has {self.spec.n_actions} actions)', 5.0, key='length')
            return
        if not self.guard.tagged(self.command_sub.topic_name, label, values, 'command'):
            return
        _, fields = messages.parse_label(label)
        if self.phase != 'running' or (not self.p['real_time'] and (
                fields.get('episode') != self.episode or fields.get('step') != self.t)):
            self.stray += 1         # not the answer to the current state: ignore it
            return
        if self.key is not None and 'step' in fields and not self.command_order.take(
                fields.get('episode', -1), fields['step']):
            self.stray += 1         # real time: older than the command applied now
            return
        a = self.spec.action_from_command(np.array(values, dtype=float))
        if not np.isfinite(a).all():
            self.log_throttled('error', f'ignoring a non-finite command {values.tolist()}',
                               5.0, key='non-finite')
            self.stray += 1
            return
        if self.p['real_time']:
            self.hold = a
        else:
            self._advance(a)

    def _on_applied(self, msg):
        label = messages.label_of(msg)
        if not self.guard.tagged('/pnac/applied_gains', label, msg.data, 'applied'):
            return
        fields = messages.parse_label(label)[1]
        episode = fields.get('episode')
        if fields.get('resumed') and self.phase == 'gains':
            episode = self.episode          # a restarted learner's gains: go on with them
        if episode is not None:
            self.applied_episode = max(self.applied_episode, episode)
            self._maybe_continue()

    def _on_reference(self, msg):
        try:
            self.env.set_reference(messages.positions_by_name(msg, self.spec.joint_names))
        except ValueError as exc:
            self.log_throttled('error', f'{self.spec.reference_topic}: {exc}; set-point kept',
                               5.0)

    def _on_hold(self, msg):
        held = self.guard.hold(msg)
        if held is None:
            return
        self.held = held
        self.get_logger().info('held by bringup at the next episode boundary' if self.held
                               else 'hold released')
        self._maybe_continue()
