"""The learner's gains writer: it waits for acknowledgements, reports, and yields to a stop."""

import numpy as np
from pnac_ros.nodes.gains_writer import GainsWriter


class FakePublisher:
    """A /pnac/gains writer whose readers never acknowledge; waits take no real time."""

    topic_name = '/pnac/gains'

    def __init__(self):
        self.sent, self.waits = [], []

    def publish(self, msg):
        self.sent.append(msg.layout.dim[0].label)

    def wait_for_all_acked(self, timeout):
        self.waits.append(timeout.nanoseconds / 1e9)
        return False


class FakeNode:
    def __init__(self):
        self.pub = FakePublisher()

    def create_publisher(self, *args):
        return self.pub


def test_an_unacknowledged_message_is_reported_and_replaced_after_ack_timeout():
    node, problems = FakeNode(), []
    writer = GainsWriter(node, None, problems.append, ack_timeout=5.0, report_every=2.0)
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    seqs = [int(label.split(' seq=')[1]) for label in node.pub.sent]
    assert [label.split(' seq=')[0] for label in node.pub.sent] == [
        'gains episode=0', 'gains episode=1'] and seqs[1] > seqs[0]
    assert sum(node.pub.waits) == 5.0 and max(node.pub.waits) <= 0.25
    assert [p.split(' after ')[1].split(' s ')[0] for p in problems] == ['2', '4', '5']
    assert writer.unacknowledged == 1


def test_a_stop_ends_the_wait_within_one_poll():
    node = FakeNode()
    writer = GainsWriter(node, None, lambda message: None, ack_timeout=120.0,
                         stopping=lambda: len(node.pub.waits) >= 3)     # a signal came
    writer.publish(np.zeros(2), 'gains episode=0')
    writer.publish(np.ones(2), 'gains episode=1')
    assert node.pub.waits == [0.25, 0.25, 0.25]         # not the 120 s of ack_timeout
    assert len(node.pub.sent) == 2


def test_flush_says_whether_every_reader_has_the_last_gains():
    node = FakeNode()
    writer = GainsWriter(node, None, lambda message: None)
    writer.publish(np.zeros(2), 'gains episode=0')
    assert writer.flush(8.0) is False and node.pub.waits == [8.0]
    node.pub.wait_for_all_acked = lambda timeout: True
    assert writer.flush(8.0) is True
