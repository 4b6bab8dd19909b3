"""
When the learner's first gains go out: readers matched and, after a resume, a state heard.

After a resume the state heard is the proof that the simulator's /pnac/step writer has
matched the learner's reader.
The gains writer keeps one sample, so a node of ``gains_readers`` still joining when the
next gains replace the first would never see them: the first gains wait for each
(``missing_readers``). A learner resumed from its checkpoint (respawned by bringup or
restarted by hand) must also learn from the episode its gains start, and that needs the
simulator's writer to have matched its reader before the episode's first state (a volatile
reader gets nothing sent before). The reader side cannot tell: the writer may discover the
reader later, and a killed learner's reader stays matched until its lease ends, so counts
prove nothing. A /pnac/step message that arrives does: the simulator streams states in an
episode, and at an episode boundary it publishes the final state again whenever a new
reader matches (its matched event; pnac_ros.nodes.simulator_status). So resumed first gains
wait for one authenticated /pnac/step message. A simulator that has not begun has no state
to send (a graph started around a resumed learner): RESUME_WAIT seconds after its writer is
seen without a message the gains go out, since its start-up waits for the learner's reader.
Every wait ends at the learner's start_timeout (a warning). The learner keeps the states
it hears before its first gains and learns them, in order, right after (LearnerNode).
"""

import time

from rclpy.clock import Clock, ClockType

__all__ = ['FirstGains']


class FirstGains:
    """Publish the learner's first gains once nothing they wait for is missing."""

    RESUME_WAIT = 5.0       # s: with the simulator's writer seen and no state (not begun)
    PERIOD = 0.02

    def __init__(self, node):
        self.node, self.label, self.resumed, self.publish = node, None, False, None
        self.heard = False      # an authenticated /pnac/step message arrived
        self.seen = None        # when the simulator's /pnac/step writer was seen (monotonic)
        self.out, self.timer = False, None

    def start(self, label, resumed, publish):
        """Wait for the readers (and after a resume a state), then call publish(label)."""
        self.label, self.resumed, self.publish = label, resumed, publish
        self.timer = self.node.create_timer(self.PERIOD, self.try_now,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def waiting_for(self, now):
        """Return what the first gains still wait for ([] when nothing)."""
        node = self.node
        missing = node.missing_readers(node.gains_pub, node.p['gains_readers'])
        if not self.resumed or self.heard:
            return missing
        if node.step_sub.get_publisher_count() == 0:
            self.seen = None
            return missing + ['a matched /pnac/step publisher (the simulator)']
        self.seen = self.seen or now
        if now - self.seen < self.RESUME_WAIT:
            return missing + ["a /pnac/step message (the simulator's writer has matched this "
                              'reader)']
        if not missing:
            node.get_logger().info(
                f'no /pnac/step message {self.RESUME_WAIT:g} s after the simulator was seen: '
                'it has not begun (its first state follows these gains)')
        return missing

    def try_now(self):
        """Publish the first gains if nothing is missing (or at start_timeout); True once out."""
        if self.out or self.publish is None:
            return self.out
        now = time.monotonic()
        missing = self.waiting_for(now)
        if missing:
            if now < self.node.deadline:
                return False
            self.node.get_logger().warning(f'start_timeout: first gains without '
                                           f'{"; ".join(missing)}')
        self.timer.cancel()
        self.out = True
        self.publish(self.label)
        return True
