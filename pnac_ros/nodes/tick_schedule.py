"""
How late a real-time loop's ticks come against their schedule (its overruns).

A steady-clock rcl timer is due every period from its start and skips the periods it
missed altogether (a late tick is not made up for, the next one is due at the next
multiple). ``TickSchedule.tick()``, called first thing in the timer's callback, follows
that schedule: it is anchored at the earliest tick seen (a tick that comes before it was
due moves the schedule there, so a late first tick does not hide later ones); each tick's
lateness is the time since it was due; a tick more than half a period late counts as late
(the command for the state it publishes then has less than half a period to arrive before
the next tick holds the old one). ``restart()`` follows a reset of the timer (its next
tick then is due one period after the reset).
"""

import math
import time

__all__ = ['TickSchedule']


class TickSchedule:
    """Count the late ticks of a timer of `period` seconds; keep the latest lateness."""

    def __init__(self, period, clock=time.monotonic):
        self.period, self.clock = period, clock
        self.due = None
        self.ticks = self.late = self.skipped = 0
        self.worst = 0.0            # seconds: the largest lateness counted

    def tick(self, count=True):
        """Take one tick now; `count` False keeps the schedule only (e.g. while starting)."""
        now = self.clock()
        if self.due is None or now < self.due:
            self.due = now
        lateness = max(now - self.due, 0.0)
        missed = math.floor(lateness / self.period)     # whole periods the timer skipped
        if count:
            self.ticks += 1
            self.late += lateness > 0.5 * self.period
            self.skipped += missed
            self.worst = max(self.worst, lateness)
        self.due += self.period * (missed + 1)
        return lateness

    def restart(self):
        """Follow a timer reset now: its next tick is due one period from now."""
        self.due = self.clock() + self.period
