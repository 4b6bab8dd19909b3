"""
The learner's /pnac/gains writer: sequence numbers, the authentication code, acknowledgements.

Each message's tag gets a rising ``seq=`` and, with a key, the HMAC code. Given the
learner's start ``epoch`` (counted in its checkpoint) the sequence numbers are
``gains_auth.epoch_seq(epoch, 1, 2, ...)``, newer than any of an earlier start whatever the
wall clock does; without one, wall-clock nanoseconds (gains_auth.next_seq).

The writer keeps one sample, so a reader that has not taken the previous gains yet would
lose them to the next. The controller needs only the newest gains; the recorder needs every
one (the bag holds every gain), and a recorder taking a flood of foreign gains on a loaded
machine fell tens of seconds behind. So the recorder acknowledges each gains message it
has written, on /pnac/recorded (``recorded seq=S``, with a key signed like the loop's
messages; a forged or unsigned one is refused and counted by the node's LoopGuard), and new
gains wait until the recorder has the previous ones. Nothing else is waited for: a reader
that never acknowledges (a stopped process, a stranger) does not delay the gains. The
writer waits for a recorder from the start when told to (``recorder=True``: bringup's
recorder is one of the learner's ``gains_readers``), else from the first acknowledgement it
hears (a ``pnac record`` started by hand). The wait never blocks the caller: ``publish``
returns at once and the gains go out from a steady-clock timer (``poll`` seconds) when the
acknowledgement is in, after ``ack_timeout`` seconds in all (a recorder that died), or as
soon as ``stopping()`` is true (the node's process got SIGINT or SIGTERM); ``on_problem``
hears of the wait after every ``report_every`` seconds. Gains that come while others wait
queue behind them and go out in order, each after the same wait (at most ``MAX_QUEUED``;
beyond, the oldest is dropped and reported). A wait that times out gives up on the
recorder: later gains go out without waiting (counted in ``not_waited``) until a recorder
acknowledges again (a respawned one acknowledges the latched gains it joins with), so a
dead recorder delays the gains once, by ``ack_timeout``, not every time. While bringup
holds the run (``hold(True)``: a respawned recorder is joining) gains wait and the latest
goes out on release.
"""

from collections import deque
import time

from pnac_ros.wire import messages, qos
from pnac_ros.wire.gains_auth import epoch_seq, next_seq
from pnac_ros.wire.messages import label_of
from pnac_ros.wire.tags import seq_of
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from std_msgs.msg import Float64MultiArray

__all__ = ['GainsWriter']

MAX_QUEUED = 100


class GainsWriter:
    """Publish gains on /pnac/gains, signed and numbered; hold them while told to."""

    def __init__(self, node, key, on_problem, ack_timeout=120.0, report_every=2.0,
                 stopping=lambda: False, poll=0.05, epoch=None, now=time.monotonic,
                 guard=None, recorder=False):
        self.pub = node.create_publisher(Float64MultiArray, 'pnac/gains', qos.LATCHED)
        self.guard = guard          # verifies /pnac/recorded (None: every answer is taken)
        # the newest seq the recorder has written; None: no recorder is waited for
        self.recorded = 0 if recorder else None
        node.create_subscription(Float64MultiArray, 'pnac/recorded', self._on_recorded,
                                 qos.RECORDED)
        self.key, self.on_problem = key, on_problem
        self.ack_timeout, self.report_every = float(ack_timeout), float(report_every)
        self.stopping, self.now, self.epoch = stopping, now, epoch
        self.seq = self.published = self.unacknowledged = 0
        self.held, self.pending = False, None
        self.waiting, self.wait_start, self.reported = deque(), 0.0, 0.0
        self.dropped = 0                # queued gains dropped (more than MAX_QUEUED)
        self.given_up, self.not_waited = False, 0   # a wait for the recorder timed out
        self.last = None                # the gains of the latest message
        self.timer = node.create_timer(poll, self.poll,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.timer.cancel()             # runs only while gains wait

    def hold(self, held):
        """Hold (True) or release (False); on release the pending gains go out."""
        self.held = bool(held)
        if not self.held and self.pending is not None:
            (theta, label), self.pending = self.pending, None
            self.publish(theta, label)

    def publish(self, theta, label):
        """Publish gains theta with tag `label` (or keep them while held or waiting)."""
        if self.held:           # a recorder is joining: these go out once it has the last
            self.pending = (theta, label)       # (later gains replace these)
            return
        if self.waiting:
            if len(self.waiting) >= MAX_QUEUED:
                self.waiting.popleft()
                self.dropped += 1
                self.on_problem(f'more than {MAX_QUEUED} gains wait for acknowledgements: '
                                'the oldest dropped')
            self.waiting.append((theta, label))     # behind the waiting ones, in order
            return
        if self.published and self._behind():
            self.waiting.append((theta, label))
            self._start_wait()
            return
        if self.given_up:
            self.not_waited += 1            # no recorder has acknowledged since a timeout
        self._send(theta, label)

    def _behind(self):
        return self.recorded is not None and self.recorded < self.seq

    def _on_recorded(self, msg):
        """Take the recorder's acknowledgement ``recorded seq=S`` (verified with a key)."""
        label = label_of(msg)
        if self.guard is not None and not self.guard.tagged('/pnac/recorded', label,
                                                            msg.data, 'recorded'):
            return
        seq = seq_of(label)
        if seq:
            self.recorded, self.given_up = max(self.recorded or 0, seq), False

    def _start_wait(self):
        self.wait_start, self.reported = self.now(), 0.0
        self.timer.reset()

    def poll(self):
        """Send the waiting gains once acknowledged, timed out or stopping; report the wait."""
        if not self.waiting:
            self.timer.cancel()
            return
        waited = self.now() - self.wait_start
        acked = not self._behind()
        if not acked and waited - self.reported >= self.report_every - 1e-9:
            if not self.reported:
                self.unacknowledged += 1
            self.reported = waited
            self.on_problem(f'the previous gains are not acknowledged by the recorder '
                            f'(/pnac/recorded) after {waited:.3g} s (waiting up to '
                            f'{self.ack_timeout:g} s before the next gains replace them)')
        if acked or waited >= self.ack_timeout or self.stopping():
            if not acked and waited >= self.ack_timeout:
                self.recorded, self.given_up = None, True
                self.on_problem(f'gave up waiting for the recorder after {waited:.3g} s: '
                                'the next gains go out without waiting until a recorder '
                                'acknowledges again')
            self._send_waiting()

    def _send_waiting(self):
        self._send(*self.waiting.popleft())
        if self.waiting:
            self._start_wait()          # the next waits for these to be acknowledged
        else:
            self.timer.cancel()

    def _send(self, theta, label):
        self.seq = (next_seq(self.seq) if self.epoch is None
                    else epoch_seq(self.epoch, self.published + 1))
        label = f'{label} seq={self.seq}'
        if self.key is not None:
            label = self.key.sign(label, theta)
        self.pub.publish(messages.array_message(theta, label))
        self.published += 1
        self.last = theta.copy()

    def flush(self, seconds=1.0):
        """
        Send waiting gains; return whether the last is recorded or every reader has it.

        Once the recorder has said it wrote the last gains, nothing is waited for (a
        stopped stranger costs the stop nothing); else the wait is for every reader's
        acknowledgement, bounded by `seconds`.
        """
        while self.waiting:
            self._send_waiting()
        if self.recorded is not None and self.recorded >= self.seq:
            return True
        return bool(self.pub.wait_for_all_acked(Duration(seconds=seconds)))
