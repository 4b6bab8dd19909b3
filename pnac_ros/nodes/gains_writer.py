"""
The learner's /pnac/gains writer: sequence numbers, the authentication code, acknowledgements.

Each message's tag gets a rising ``seq=`` and, with a key, the HMAC code. Given the
learner's start ``epoch`` (counted in its checkpoint) the sequence numbers are
``gains_auth.epoch_seq(epoch, 1, 2, ...)``, newer than any of an earlier start whatever the
wall clock does; without one, wall-clock nanoseconds (gains_auth.next_seq). The writer
keeps one sample, so a reader that has not acknowledged the previous gains yet (a recorder
still matching a respawned learner, a busy one: a recorder taking a flood of
foreign gains on a loaded machine fell tens of seconds behind) would lose them to the next:
before publishing, it waits for that, reporting through ``on_problem`` after every
``report_every`` seconds of waiting, up to ``ack_timeout`` in all (a reader that never
answers) or until ``stopping()`` is true (the node's process got SIGINT or SIGTERM:
the wait must not keep it from stopping); only then do the next gains replace them. While
bringup holds the run
(``hold(True)``: a respawned recorder is joining) gains wait and the latest goes out on
release.
"""

from pnac_ros.wire import messages, qos
from pnac_ros.wire.gains_auth import epoch_seq, next_seq
from rclpy.duration import Duration
from std_msgs.msg import Float64MultiArray

__all__ = ['GainsWriter']


class GainsWriter:
    """Publish gains on /pnac/gains, signed and numbered; hold them while told to."""

    def __init__(self, node, key, on_problem, ack_timeout=120.0, report_every=2.0,
                 stopping=lambda: False, poll=0.25, epoch=None):
        self.pub = node.create_publisher(Float64MultiArray, 'pnac/gains', qos.LATCHED)
        self.key, self.on_problem = key, on_problem
        self.ack_timeout, self.report_every = float(ack_timeout), float(report_every)
        self.stopping, self.poll = stopping, float(poll)
        self.epoch = epoch
        self.seq = self.published = self.unacknowledged = 0
        self.held, self.pending = False, None
        self.last = None                # the gains of the latest message

    def hold(self, held):
        """Hold (True) or release (False); on release the pending gains go out."""
        self.held = bool(held)
        if not self.held and self.pending is not None:
            (theta, label), self.pending = self.pending, None
            self.publish(theta, label)

    def publish(self, theta, label):
        """Publish gains theta with tag `label` (or keep them pending while held)."""
        if self.held:           # a recorder is joining: these go out once it has the last
            self.pending = (theta, label)       # (later gains replace these)
            return
        if self.published:
            self._wait_for_acknowledgements()
        self.seq = (next_seq(self.seq) if self.epoch is None
                    else epoch_seq(self.epoch, self.published + 1))
        label = f'{label} seq={self.seq}'
        if self.key is not None:
            label = self.key.sign(label, theta)
        self.pub.publish(messages.array_message(theta, label))
        self.published += 1
        self.last = theta.copy()

    def _wait_for_acknowledgements(self):
        """Wait until every reader has the previous gains, reporting, up to ack_timeout."""
        waited, reported = 0.0, 0.0
        while waited < self.ack_timeout and not self.stopping():
            step = min(self.poll, self.ack_timeout - waited)
            if self.pub.wait_for_all_acked(Duration(seconds=step)):
                return
            waited += step
            if waited - reported >= self.report_every - 1e-9 or waited >= self.ack_timeout:
                if not reported:
                    self.unacknowledged += 1
                reported = waited
                self.on_problem(f'the previous gains are not acknowledged by every reader of '
                                f'/pnac/gains after {waited:g} s (waiting up to '
                                f'{self.ack_timeout:g} s before the next gains replace them)')

    def flush(self, seconds=1.0):
        """Wait (bounded) until every reader has the last gains; return whether they have."""
        return bool(self.pub.wait_for_all_acked(Duration(seconds=seconds)))
