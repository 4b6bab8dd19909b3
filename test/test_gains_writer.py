"""The learner's gains writer: waits for acknowledgements off the caller, reports, stops."""

import numpy as np
from pnac_ros.nodes.gains_writer import GainsWriter


class FakePublisher:
    """A /pnac/gains writer whose readers acknowledge only when told to."""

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


class Endpoint:
    def __init__(self, gid):
        self.endpoint_gid = [gid]


class FakeNode:
    def __init__(self):
        self.pub, self.timer = FakePublisher(), FakeTimer()
        self.readers = [Endpoint(1), Endpoint(2)]

    def get_subscriptions_info_by_topic(self, topic):
        assert topic == '/pnac/gains'
        return list(self.readers)

    def create_publisher(self, *args):
        return self.pub

    def create_timer(self, period, callback, clock=None):
        self.period = period
        return self.timer


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _writer(node, clock, **kwargs):
    return GainsWriter(node, None, kwargs.pop('problems', []).append, now=clock, **kwargs)


def _tags(node):
    return [label.split(' seq=')[0] for label in node.pub.sent]


def test_publish_never_waits_and_the_gains_go_out_once_acknowledged():
    node, clock = FakeNode(), Clock()
    writer = _writer(node, clock)
    assert not node.timer.running                   # idle: no polling
    writer.publish(np.zeros(2), 'gains episode=0')  # the first: out at once
    writer.publish(np.ones(2), 'gains episode=1')   # returns at once: not acknowledged yet
    assert _tags(node) == ['gains episode=0'] and node.timer.running
    assert all(w == 0.0 for w in node.pub.waits)    # no blocking wait on the caller
    writer.publish(2 * np.ones(2), 'gains episode=2')   # queued behind them
    clock.t += 0.3
    writer.poll()
    assert _tags(node) == ['gains episode=0']
    node.pub.acked = True
    writer.poll()
    assert _tags(node) == ['gains episode=0', 'gains episode=1'] and node.timer.running
    writer.poll()
    assert _tags(node) == ['gains episode=0', 'gains episode=1', 'gains episode=2']
    assert not node.timer.running
    seqs = [int(label.split(' seq=')[1]) for label in node.pub.sent]
    assert seqs == sorted(seqs) and writer.last.tolist() == [2.0, 2.0]


def test_the_queue_is_bounded_and_a_drop_is_reported():
    from pnac_ros.nodes.gains_writer import MAX_QUEUED
    node, clock, problems = FakeNode(), Clock(), []
    writer = _writer(node, clock, problems=problems)
    for k in range(MAX_QUEUED + 3):
        writer.publish(np.zeros(2), f'gains episode={k}')
    assert len(writer.waiting) == MAX_QUEUED and writer.dropped == 2
    assert writer.waiting[0][1] == 'gains episode=3' and len(problems) == 2


def test_an_unacknowledged_message_is_reported_and_replaced_after_ack_timeout():
    node, clock, problems = FakeNode(), Clock(), []
    writer = _writer(node, clock, problems=problems, ack_timeout=5.0, report_every=2.0)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    for _ in range(11):                             # 5.5 s of polls, 0.5 s apart
        clock.t += 0.5
        writer.poll()
    assert _tags(node) == ['gains episode=0', 'gains episode=1']
    assert [p.split(' after ')[1].split(' s')[0] for p in problems] == ['2', '4', '5']
    assert 'gave up waiting' in problems[-1]
    assert writer.unacknowledged == 1 and not node.timer.running


def test_a_reader_that_never_acknowledges_delays_the_gains_once_not_every_time():
    node, clock, problems = FakeNode(), Clock(), []
    writer = _writer(node, clock, problems=problems, ack_timeout=5.0)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    clock.t += 5.0
    writer.poll()                                   # timed out: given up on these readers
    assert _tags(node) == ['gains episode=0', 'gains episode=1']
    writer.publish(2 * np.ones(2), 'gains episode=2')   # the same readers: no wait
    writer.publish(3 * np.ones(2), 'gains episode=3')
    assert _tags(node)[2:] == ['gains episode=2', 'gains episode=3'] and writer.not_waited == 2
    assert not node.timer.running
    node.readers.append(Endpoint(3))                # a reader joins (a respawned recorder)
    writer.publish(4 * np.ones(2), 'gains episode=4')
    assert len(node.pub.sent) == 4 and node.timer.running   # it is waited for again
    node.pub.acked = True
    writer.poll()
    assert _tags(node)[-1] == 'gains episode=4' and writer.given_up is None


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


def test_with_an_epoch_the_sequence_numbers_ignore_the_clock():
    from pnac_ros.wire.gains_auth import epoch_seq
    node, clock = FakeNode(), Clock()
    node.pub.acked = True
    writer = _writer(node, clock, epoch=7)
    for k in range(3):
        writer.publish(np.zeros(2), f'gains episode={k}')
    assert [int(label.split(' seq=')[1]) for label in node.pub.sent] == [
        epoch_seq(7, 1), epoch_seq(7, 2), epoch_seq(7, 3)]
