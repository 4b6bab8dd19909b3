"""
What the simulator node waits for at start-up, watches for, and reports on /diagnostics.

A mixin of SimulatorNode (pnac_ros.nodes.simulator), kept apart so that the node's module
holds the episode loop only.
"""

import time

from pnac_ros.nodes.matches import unmatched

__all__ = ['SimulatorStatus']


class SimulatorStatus:
    """The start-up conditions, the new-controller watch and the simulator's diagnostics."""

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

    def _repeat_for_a_new_controller(self):
        """
        Publish the current state again when a new /pnac/command writer appears.

        A controller that restarts in the middle of an episode never received the state
        whose command is due (/pnac/step is not latched): it goes out again when the new
        writer is seen, and once more whenever another /pnac/step reader matches before
        the command arrives (the new controller's reader may match after its writer). The
        repeated record has the same episode and step; readers that have it skip it.
        """
        writers = self.command_sub.get_publisher_count()
        readers = self.step_pub.get_subscription_count()
        if writers > self.command_writers or (self.repeat_for is not None
                                              and readers > self.step_readers):
            self._publish_again(lambda message: self.get_logger().warning(
                f'a new /pnac/command publisher: {message}'))
            self.deadline = time.monotonic() + self.p['step_timeout']
        self.command_writers, self.step_readers = writers, readers

    def _on_step_reader(self, info):
        """Note a new match of the /pnac/step writer (its matched event)."""
        if info.total_count_change > 0:
            self.reader_joined = True

    def _repeat_for_a_new_reader(self):
        """
        Publish the final state again after a /pnac/step reader matched at a boundary.

        A learner respawned while the simulator waits for its gains sends them only once a
        /pnac/step message has reached it (pnac_ros.nodes.first_gains): the proof that this
        writer has matched its reader, so that it gets the next episode from its first
        state. Matched counts cannot tell (the killed learner's reader stays matched until
        its lease ends); the matched event counts each new match (``total_count_change``).
        Once per watchdog tick at most, however many readers matched (a stranger making
        and dropping readers costs one copy per tick); readers that have the state skip it.
        """
        joined, self.reader_joined = self.reader_joined, False
        if joined and self.phase == 'gains':
            self.repeated += 1
            self.get_logger().info(f'a new /pnac/step reader: the final state of episode '
                                   f'{self.episode - 1} (step {self.t}) published again')
            self.step_pub.publish(self.steps.msg)

    def _repeat_unanswered(self):
        """
        Publish the current state again when its command is ``state_repeat`` seconds late.

        A sample can be lost on its way (on a busy machine under a flood of other messages,
        a reader's transport queue overflows) and is then only repaired by the writer's
        next heartbeat, if at all before step_timeout. The controller answers a repeated
        state with the command it drew for it; readers that have the state skip it. The
        step_timeout still counts from the first time the state went out.
        """
        period = self.p['state_repeat']
        if self.sent_at is None or period <= 0 or time.monotonic() - self.sent_at < period:
            return
        self.sent_at = time.monotonic()
        self._publish_again(lambda message: self.log_throttled(
            'warning', f'no /pnac/command after {period:g} s: {message}', 5.0))

    def _publish_again(self, log):
        """Publish the current state again (counted); `log` gets what was published."""
        self.repeat_for = (self.episode, self.t)
        self.repeated += 1
        log(f'episode {self.episode} step {self.t} published again')
        self.step_pub.publish(self.steps.msg)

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
            'ignored commands': self.stray, 'foreign messages': self.guard.total,
            **self.guard.values(), 'states published again': self.repeated,
            'episodes started without new gains': self.learner_timeouts}
        if self.p['real_time']:
            values.update({'late ticks (> half a period)': self.schedule.late,
                           'skipped periods': self.schedule.skipped,
                           'latest tick (ms)': self.schedule.worst * 1e3})
        if self.rewards is not None:
            values['rewards received'] = self.rewards.received
        return level, message, values
