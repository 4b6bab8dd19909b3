"""
Log throttling that costs nothing while it holds a message back.

rclpy's own ``throttle_duration_sec`` looks up the caller's frame and source file (about
0.3 ms here, with file-system calls) before it checks the period, on every call: under a
flood of bad messages (foreign gains, malformed commands) that made each rejected message
cost ~0.3 ms of the node's single executor thread, and on busy cores the states behind them
waited. ``Throttle.allow`` is a dictionary lookup and a clock read.
"""

import time

__all__ = ['Throttle']


class Throttle:
    """At most one message per key per period; counts what it held back."""

    def __init__(self, clock=time.monotonic):
        self._clock = clock
        self._next, self._held = {}, {}

    def allow(self, key, period):
        """Return True if a message for `key` may go out now (then the period starts)."""
        now = self._clock()
        if now < self._next.get(key, float('-inf')):
            self._held[key] = self._held.get(key, 0) + 1
            return False
        self._next[key] = now + period
        return True

    def held(self, key):
        """Return (and reset) how many messages for `key` were held back since the last."""
        return self._held.pop(key, 0)
