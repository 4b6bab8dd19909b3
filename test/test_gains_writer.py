"""The learner's gains writer: waits for the recorder's acknowledgements off the caller."""

import numpy as np
from pnac_ros.nodes.gains_writer import GainsWriter
from pnac_ros.nodes.loop_guard import LoopGuard
from pnac_ros.wire import messages
from pnac_ros.wire.gains_auth import GainsKey
from pnac_ros.wire.tags import seq_of


class FakePublisher:
    """A /pnac/gains writer whose DDS readers acknowledge only when told to."""

    topic_name = '/pnac/gains'

    def __init__(self):
        self.sent, self.waits, self.acked = [], [], False

    def publish(self, msg):
        self.sent.append(msg.layout.dim[0].label)

    def wait_for_all_acked(self, timeout):
        self.waits.append(timeout.nanoseconds / 1e9)
        return self.acked


class FakeTimer:
    def __init__(self):
        self.running = True

    def cancel(self):
        self.running = False

    def reset(self):
        self.running = True


class FakeNode:
    def __init__(self):
        self.pub, self.timer, self.logged = FakePublisher(), FakeTimer(), []

    def create_publisher(self, *args):
        return self.pub

    def create_subscription(self, msg_type, topic, callback, qos):
        assert topic == 'pnac/recorded'
        self.on_recorded = callback

    def create_timer(self, period, callback, clock=None):
        self.period = period
        return self.timer

    def log_throttled(self, level, text, period, key=None):
        self.logged.append(text)

    def record(self, k=-1, key=None):
        """Acknowledge the k-th gains message sent, as the recorder does (signed with `key`)."""
        label = messages.tag('recorded', seq=seq_of(self.pub.sent[k]))
        if key is not None:
            label = key.sign(label, ())
        self.on_recorded(messages.array_message((), label))


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _writer(node, clock, **kwargs):
    kwargs.setdefault('recorder', True)
    return GainsWriter(node, kwargs.pop('key', None), kwargs.pop('problems', []).append,
                       now=clock, **kwargs)


def _tags(node):
    return [label.split(' seq=')[0] for label in node.pub.sent]


def test_publish_never_waits_and_the_gains_go_out_once_recorded():
    node, clock = FakeNode(), Clock()
    writer = _writer(node, clock)
    assert not node.timer.running                   # idle: no polling
    writer.publish(np.zeros(2), 'gains episode=0')  # the first: out at once
    writer.publish(np.ones(2), 'gains episode=1')   # returns at once: not recorded yet
    assert _tags(node) == ['gains episode=0'] and node.timer.running
    assert node.pub.waits == []                     # no blocking wait on the caller
    writer.publish(2 * np.ones(2), 'gains episode=2')   # queued behind them
    clock.t += 0.3
    node.pub.acked = True                           # the DDS readers have it: not enough
    writer.poll()
    assert _tags(node) == ['gains episode=0']
    node.record()
    writer.poll()
    assert _tags(node) == ['gains episode=0', 'gains episode=1'] and node.timer.running
    writer.poll()                                   # episode 1's not recorded yet
    assert len(node.pub.sent) == 2
    node.record()
    writer.poll()
    assert _tags(node) == ['gains episode=0', 'gains episode=1', 'gains episode=2']
    assert not node.timer.running
    seqs = [int(label.split(' seq=')[1]) for label in node.pub.sent]
    assert seqs == sorted(seqs) and writer.last.tolist() == [2.0, 2.0]


def test_a_reader_that_never_acknowledges_delays_nothing():
    # No recorder in the run: the DDS readers' acknowledgements (a stopped stranger's too)
    # are not waited for at all.
    node, clock = FakeNode(), Clock()
    writer = _writer(node, clock, recorder=False)
    for k in range(5):
        writer.publish(k * np.ones(2), f'gains episode={k}')
    assert _tags(node) == [f'gains episode={k}' for k in range(5)]
    assert not writer.waiting and node.pub.waits == [] and writer.not_waited == 0
    # A recorder started by hand: its first acknowledgement starts the waits.
    node.record()
    writer.publish(5 * np.ones(2), 'gains episode=5')
    writer.publish(6 * np.ones(2), 'gains episode=6')
    assert _tags(node)[-1] == 'gains episode=5' and len(writer.waiting) == 1


def test_the_queue_is_bounded_and_a_drop_is_reported():
    from pnac_ros.nodes.gains_writer import MAX_QUEUED
    node, clock, problems = FakeNode(), Clock(), []
    writer = _writer(node, clock, problems=problems)
    for k in range(MAX_QUEUED + 3):
        writer.publish(np.zeros(2), f'gains episode={k}')
    assert len(writer.waiting) == MAX_QUEUED and writer.dropped == 2
    assert writer.waiting[0][1] == 'gains episode=3' and len(problems) == 2


def test_an_unrecorded_message_is_reported_and_replaced_after_ack_timeout():
    node, clock, problems = FakeNode(), Clock(), []
    writer = _writer(node, clock, problems=problems, ack_timeout=5.0, report_every=2.0)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    for _ in range(11):                             # 5.5 s of polls, 0.5 s apart
        clock.t += 0.5
        writer.poll()
    assert _tags(node) == ['gains episode=0', 'gains episode=1']
    assert [p.split(' after ')[1].split(' s')[0] for p in problems] == ['2', '4', '5']
    assert 'gave up waiting for the recorder' in problems[-1]
    assert writer.unacknowledged == 1 and not node.timer.running


def test_a_dead_recorder_delays_the_gains_once_and_a_respawned_one_is_waited_for():
    node, clock = FakeNode(), Clock()
    writer = _writer(node, clock, ack_timeout=5.0)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    clock.t += 5.0
    writer.poll()                                   # timed out: given up on the recorder
    assert _tags(node) == ['gains episode=0', 'gains episode=1']
    writer.publish(2 * np.ones(2), 'gains episode=2')   # no recorder: no wait
    writer.publish(3 * np.ones(2), 'gains episode=3')
    assert _tags(node)[2:] == ['gains episode=2', 'gains episode=3'] and writer.not_waited == 2
    assert not node.timer.running
    node.record()                                   # a respawned recorder has the latched one
    writer.publish(4 * np.ones(2), 'gains episode=4')
    writer.publish(5 * np.ones(2), 'gains episode=5')
    assert len(node.pub.sent) == 5 and node.timer.running   # it is waited for again
    node.record()
    writer.poll()
    assert _tags(node)[-1] == 'gains episode=5' and not writer.given_up


def test_with_a_key_only_the_recorders_signed_acknowledgements_count():
    key = GainsKey(bytes(range(32))).bound('run=r task=t region=g')
    node, clock = FakeNode(), Clock()
    guard = LoopGuard(node, key)
    writer = _writer(node, clock, key=key, guard=guard)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    node.record()                                   # unsigned: a stranger's
    node.record(key=GainsKey(bytes(32)).bound('run=r task=t region=g'))    # another key
    node.on_recorded(messages.array_message((), key.sign('gains seq=99', ())))  # other kind
    writer.poll()
    assert len(node.pub.sent) == 1 and guard.foreign['/pnac/recorded'] == 3
    assert all('foreign message on /pnac/recorded' in t for t in node.logged)
    node.record(key=key)
    writer.poll()
    assert _tags(node) == ['gains episode=0', 'gains episode=1']


def test_a_stop_sends_the_waiting_gains_at_the_next_poll():
    node, clock, stop = FakeNode(), Clock(), []
    writer = _writer(node, clock, ack_timeout=120.0, stopping=lambda: bool(stop))
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    clock.t += 0.05
    writer.poll()
    assert len(node.pub.sent) == 1
    stop.append('SIGTERM')
    writer.poll()                                   # not the 120 s of ack_timeout
    assert _tags(node) == ['gains episode=0', 'gains episode=1']


def test_held_gains_wait_for_the_release():
    node, clock = FakeNode(), Clock()
    writer = _writer(node, clock)
    writer.hold(True)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    assert node.pub.sent == []
    writer.hold(False)
    assert _tags(node) == ['gains episode=1']


def test_flush_sends_the_waiting_gains_and_says_whether_every_reader_has_them():
    node, clock = FakeNode(), Clock()
    writer = _writer(node, clock)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    assert writer.flush(8.0) is False and node.pub.waits[-1] == 8.0
    assert _tags(node) == ['gains episode=0', 'gains episode=1']
    node.pub.acked = True
    assert writer.flush(8.0) is True
    node.pub.acked = False          # a stopped reader: the recorder's answer is enough
    node.record()
    waits = len(node.pub.waits)
    assert writer.flush(8.0) is True and len(node.pub.waits) == waits


def test_with_an_epoch_the_sequence_numbers_ignore_the_clock():
    from pnac_ros.wire.gains_auth import epoch_seq
    node, clock = FakeNode(), Clock()
    writer = _writer(node, clock, epoch=7, recorder=False)
    for k in range(3):
        writer.publish(np.zeros(2), f'gains episode={k}')
    assert [int(label.split(' seq=')[1]) for label in node.pub.sent] == [
        epoch_seq(7, 1), epoch_seq(7, 2), epoch_seq(7, 3)]


def test_the_recorder_answers_only_the_learners_verified_gains_and_never_raises():
    from pnac_ros.nodes.loop_guard import MAX_VALUES
    from pnac_ros.nodes.recorder import RecorderNode
    from rclpy.serialization import serialize_message
    key = GainsKey(bytes(range(32))).bound('run=r task=t region=g')
    sent = []
    recorder = type('Recorder', (), {'key': key})()
    recorder.acks = type('Pub', (), {'publish': lambda self, msg: sent.append(msg)})()

    def gains(label, values=(1.0, 2.0)):
        return serialize_message(messages.array_message(values, label))
    for data in (b'\x00\x01\x00\x00 not a gains message',          # raw bytes, not CDR
                 gains('gains episode=1 seq=5'),                     # unsigned: a stranger's
                 gains(key.sign('gains episode=1', (1.0, 2.0))),     # signed, no seq
                 gains(key.sign('applied episode=1 seq=5', (1.0, 2.0))),    # another kind
                 gains(key.sign('gains seq=6', [0.0] * (MAX_VALUES + 1)),
                       [0.0] * (MAX_VALUES + 1))):                   # oversized
        RecorderNode._acknowledge(recorder, data)
    assert sent == []
    RecorderNode._acknowledge(recorder, gains(key.sign('gains episode=1 seq=7', (1.0, 2.0))))
    (answer,) = sent
    label = messages.label_of(answer)
    assert seq_of(label) == 7 and key.verify(label, (), 'recorded') and len(answer.data) == 0
    recorder.key = None                     # authentication off: any seq is answered
    RecorderNode._acknowledge(recorder, gains('gains episode=2 seq=8'))
    assert messages.label_of(sent[-1]) == 'recorded seq=8'
