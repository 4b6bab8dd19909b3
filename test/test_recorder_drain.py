"""
A recorder that lags behind loses none of the last messages of the writers stopped before it.

The writer waits (bounded) until every reader has acknowledged its samples, as the
simulator does at its stop (nodes.delivery); the recorder, stopped after it, takes what is
still queued until every one of its queues is empty (RecorderNode.drained), as run_node
drains it.
"""

import threading
import time

from graph_helpers import CONFIG, GraphContext, queued_subscription
from pnac_ros.bags.reader import read_bag
from pnac_ros.nodes.delivery import wait_delivered
from pnac_ros.nodes.recorder import RecorderNode
from pnac_ros.nodes.runner import drain, make_executor
from pnac_ros.wire import qos
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

N = 1500


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Writer:
    def __init__(self, topic, acked, clock):
        self.topic_name, self.acked, self.clock, self.asked = topic, acked, clock, []

    def wait_for_all_acked(self, timeout):
        self.asked.append(timeout.nanoseconds * 1e-9)
        self.clock.now += 1.5                       # each wait takes 1.5 s here
        return self.acked


def test_the_waits_share_one_bound_and_name_what_was_not_acknowledged():
    clock = FakeClock()
    pubs = [Writer('/pnac/step', True, clock), None, Writer('/joint_states', False, clock),
            Writer('/clock', False, clock)]
    assert wait_delivered(pubs, 4.0, clock=clock) == ['/joint_states', '/clock']
    assert [p.asked for p in pubs if p is not None] == [[4.0], [2.5], [1.0]]


def test_the_drain_takes_every_queued_message_and_ends_on_empty_queues():
    taken = []

    def sub(topic, queued):
        return queued_subscription(queued, lambda d: taken.append((topic, d)), JointState,
                                   raw=True)
    node = type('Recorder', (), {'DRAIN_PASS_SECONDS': RecorderNode.DRAIN_PASS_SECONDS})()
    node.bag = type('Bag', (), {'closed': False})()
    node.subscriptions_by_topic = {'/a': ('A', sub('/a', [b'1', b'2'])),
                                   '/b': ('B', sub('/b', [])), '/c': ('C', sub('/c', [b'3']))}
    assert RecorderNode.drained(node) is False      # it took 3: look again
    assert taken == [('/a', b'1'), ('/a', b'2'), ('/c', b'3')]
    node.subscriptions_by_topic['/b'][1].handle.queued.append(b'4')     # one more came
    assert RecorderNode.drained(node) is False and taken[-1] == ('/b', b'4')
    assert RecorderNode.drained(node) is True and len(taken) == 4      # every queue empty
    node.subscriptions_by_topic['/a'][1].handle.queued.append(b'5')
    node.bag.closed = True                          # a closed bag takes nothing more
    assert RecorderNode.drained(node) is True and len(taken) == 4
    assert all(all(sub.handle.raw) for _, sub in node.subscriptions_by_topic.values())


def test_a_drain_pass_under_a_flood_that_never_ends_is_bounded():
    class Endless(list):
        def pop(self, index):
            return b'x'

        def __bool__(self):
            return True
    taken = []
    flooded = queued_subscription([], taken.append, JointState, raw=True)
    flooded.handle.queued = Endless()
    node = type('Recorder', (), {'DRAIN_PASS_SECONDS': 0.05})()
    node.bag = type('Bag', (), {'closed': False})()
    node.subscriptions_by_topic = {'/pnac/gains': ('G', flooded)}
    assert RecorderNode.drained(node) is False and taken      # it ends, and looks again


@pytest.mark.timeout(120)
def test_a_lagging_recorder_has_every_message_in_its_bag(ros_domain, tmp_path):
    bag = tmp_path / 'lag.mcap'
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as rec_ctx, \
            GraphContext(ros_domain) as pub_ctx:
        recorder = RecorderNode(context=rec_ctx, parameter_overrides=[
            Parameter('bag', value=str(bag)), Parameter('record_topics', value=['/joint_states']),
            Parameter('params_file', value=str(CONFIG / 'ubot.yaml'))])
        write = recorder.bag.write

        def slow_write(*args):                      # a recorder on a loaded machine
            time.sleep(0.0005)
            write(*args)
        recorder.bag.write = slow_write
        executor = make_executor(rec_ctx)
        executor.add_node(recorder)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)
        thread = threading.Thread(target=spin, daemon=True)
        thread.start()
        writer = Node('writer', context=pub_ctx)
        pub = writer.create_publisher(JointState, '/joint_states', qos.STATE)
        try:
            sub = recorder.subscriptions_by_topic['/joint_states'][1]
            end = time.monotonic() + 30
            while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
                assert time.monotonic() < end, 'the recorder and the writer did not match'
                time.sleep(0.02)
            for i in range(N):
                msg = JointState(name=['x'], position=[float(i)])
                msg.header.stamp.sec = i
                pub.publish(msg)
            assert wait_delivered([pub], 60.0) == []
            lag = N - recorder.messages                  # acknowledged, not all taken yet
        finally:
            writer.destroy_node()                   # the writer is gone, as at the stop
            stop.set()
            thread.join(10)
        assert not thread.is_alive()
        start = time.monotonic()
        drain(executor, recorder.DRAIN_SECONDS, until=recorder.drained)
        drained_for = time.monotonic() - start
        executor.shutdown()
        recorder.destroy_node()
    stamps = [m for m in read_bag(bag).messages if m.topic == '/joint_states']
    assert len(stamps) == N, (len(stamps), lag, drained_for)
    assert drained_for < recorder.DRAIN_SECONDS      # it ended on the empty queues
    print(f'lag at the acknowledgement: {lag} messages; drained in {drained_for:.2f} s')
