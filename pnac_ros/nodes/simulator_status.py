"""
What the simulator node waits for at start-up, and what it reports on /diagnostics.

A mixin of SimulatorNode (pnac_ros.nodes.simulator), kept apart so that the node's module
holds the episode loop only.
"""

import time

from pnac_ros.nodes.matches import unmatched

__all__ = ['SimulatorStatus']


class SimulatorStatus:
    """The start-up conditions (``_missing``) and the diagnostics of the simulator node."""

    def _missing(self):
        missing = self.missing_readers(self.step_pub, self.p['wait_for_nodes'])
        missing += unmatched(self, self.matches.reports, self.p['wait_for_nodes'], [
            pub.topic_name for pub in (self.step_pub, self.clock_pub, self.joint_pub)]
            + [self.command_sub.topic_name])
        if self.rewards is not None and self.rewards.sub.get_publisher_count() < 1:
            missing.append(f'a matched publisher on {self.rewards.sub.topic_name} (the '
                           "task's rewards)")
        if self.command_sub.get_publisher_count() < 1:
            missing.append('a matched /pnac/command publisher (the controller)')
        if self.applied_episode < 0:
            missing.append("the controller's /pnac/applied_gains for the learner's initial "
                           'gains (episode=0)')
        for pub in (self.clock_pub, self.joint_pub):   # every reader the graph knows of
            known = len(self.get_subscriptions_info_by_topic(pub.topic_name))
            if pub.get_subscription_count() < known:
                missing.append(f'{known} matched subscriptions on {pub.topic_name}')
        return missing

    def wall_seconds(self):
        """Return the wall-clock seconds since the first state (until the end, if done)."""
        if self._wall0 is None:
            return 0.0
        return (self._wall1 or time.monotonic()) - self._wall0

    def _diagnose(self):
        rate = self.reporter.rate(self.sim_steps)
        wall = self.wall_seconds()
        sim = self.sim_steps * self.dt_ns * 1e-9
        level = {'starting': 'WARN', 'failed': 'ERROR'}.get(self.phase, 'OK')
        message = {'starting': f'waiting: {"; ".join(self._missing())}',
                   'failed': self.message}.get(self.phase, self.phase)
        values = {
            'episode': self.episode, 'step': self.t, 'steps': self.sim_steps,
            'return': self.returns[-1] if self.returns else float('nan'),
            'falls': self.falls, 'loop rate (steps/s)': rate,
            'real-time factor': sim / wall if wall > 0 else float('nan'),
            'mode': 'real time' if self.p['real_time'] else 'lock-step',
            'ignored commands': self.stray, 'states published again': self.repeated,
            'episodes started without new gains': self.learner_timeouts}
        if self.rewards is not None:
            values['rewards received'] = self.rewards.received
        return level, message, values
