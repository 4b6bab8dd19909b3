"""
The controller's first command waits for every /pnac/command reader, off the callback.

Before its first command the controller lets every reader the graph knows of match (a
recorder whose reader matches late would miss the first commands), for at most
``seconds``. The wait never blocks the executor that also serves /pnac/gains and the
watchdog: a state that comes before the readers are matched is kept (the latest one) and
handled again from a steady-clock timer every ``poll`` seconds until they are, or until the
deadline; then the wait is over for the life of the node.
"""

import time

from rclpy.clock import Clock, ClockType

__all__ = ['ReadersWait']


class ReadersWait:
    """Defer the states that come before every reader of a publisher is matched."""

    def __init__(self, node, publisher, handle, seconds=2.0, poll=0.005):
        self.node, self.publisher, self.handle = node, publisher, handle
        self.seconds, self.poll = float(seconds), float(poll)
        self.done, self.deadline = False, None
        self.deferred, self.timer, self.deferrals = None, None, 0

    def _matched(self):
        known = len(self.node.get_subscriptions_info_by_topic(self.publisher.topic_name))
        return self.publisher.get_subscription_count() >= known

    def ready(self, msg):
        """Return True once the readers are matched (or the deadline passed); else keep `msg`."""
        if self.done:
            return True
        now = time.monotonic()
        if self.deadline is None:
            self.deadline = now + self.seconds
        if self._matched() or now >= self.deadline:
            self.done, self.deferred = True, None
            if self.timer is not None:
                self.timer.cancel()
            return True
        self.deferred = msg             # the latest state: handled once they are
        self.deferrals += 1
        if self.timer is None:
            self.timer = self.node.create_timer(self.poll, self._retry,
                                                clock=Clock(clock_type=ClockType.STEADY_TIME))
        return False

    def _retry(self):
        msg, self.deferred = self.deferred, None
        if msg is None:
            self.timer.cancel()
            return
        self.handle(msg)                # which asks ready(msg) again
