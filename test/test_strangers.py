"""
What a stranger on the domain can make a node keep: nothing unbounded.

The recorder records an allow-list (its record_topics and the graph's topics), so a node
that creates a thousand topics adds nothing to the bag; the start-up handshake keeps the
reports of the nodes it asks about only; bringup's monitor counts foreign gains and keeps
the first FOREIGN_KEPT.
"""

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from graph_helpers import CONFIG, GraphContext, Spinner
from pnac_ros.bags.reader import read_bag
from pnac_ros.nodes.matches import MatchAnnouncer, MATCHED_TOPIC, MAX_REPORTS
from pnac_ros.nodes.monitor import FOREIGN_KEPT, MonitorNode
from pnac_ros.nodes.recorder import RecorderNode
from pnac_ros.wire import messages, qos
from pnac_ros.wire.gains_auth import create_key_file, GainsKey
from pnac_ros.wire.topics import TOPICS
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

STRANGE_TOPICS = 1000
GRAPH_TOPICS = {t.name for t in TOPICS}


@pytest.mark.timeout(180)
def test_a_recorder_records_none_of_a_thousand_topics_a_stranger_creates(ros_domain, tmp_path):
    bag = tmp_path / 'strangers.mcap'
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as rec_ctx, \
            GraphContext(ros_domain) as other:
        recorder = RecorderNode(context=rec_ctx, parameter_overrides=[
            Parameter('bag', value=str(bag)), Parameter('record_topics', value=['/clock']),
            Parameter('params_file', value=str(CONFIG / 'ubot.yaml'))])
        stranger = Node('stranger', context=other)
        topics = [f'/pnac/s{i}' for i in range(STRANGE_TOPICS // 2)] + [
            f'/x{i}' for i in range(STRANGE_TOPICS - STRANGE_TOPICS // 2)]
        pubs = [stranger.create_publisher(Float64MultiArray, t, qos.LATCHED) for t in topics]
        bringup = Node('bringup', context=other)          # a graph topic that comes later
        hold = bringup.create_publisher(Float64MultiArray, 'pnac/hold', qos.LATCHED)
        spinner = Spinner(rec_ctx, [recorder])
        try:
            def seen():
                names = {t for t, _ in recorder.get_topic_names_and_types()}
                return set(topics) | {'/pnac/hold'} <= names
            spinner.wait_for(seen, 60, "the recorder's graph to list the stranger's topics")
            for pub in pubs:
                pub.publish(messages.array_message([1.0], 'gains episode=1'))
            hold.publish(messages.array_message([1.0], 'hold seq=1'))
            spinner.wait_for(lambda: '/pnac/hold' in recorder.bag.channels, 30,
                             'the recorder to record /pnac/hold (a graph topic, later)')
            recorded = set(recorder.subscriptions_by_topic)
            assert {'/clock', '/pnac/hold'} <= recorded <= GRAPH_TOPICS
            assert not recorded & set(topics)
        finally:
            spinner.close()
            stranger.destroy_node()
            bringup.destroy_node()
            recorder.destroy_node()
    channels = set(read_bag(bag).channels)
    assert '/pnac/hold' in channels and not channels & set(topics)


class Announcer:
    """A stand-in for a node: MatchAnnouncer needs create_subscription/publisher/timer."""

    def __init__(self):
        self.callback = None

    def create_subscription(self, msg_type, topic, callback, profile):
        assert topic == MATCHED_TOPIC
        self.callback = callback

    def create_publisher(self, *args):
        return None

    def create_timer(self, *args, **kwargs):
        return None


def _report(name, n=1, value='1'):
    values = [KeyValue(key=f'/t{i}', value=value) for i in range(n)]
    return DiagnosticStatus(name=name, values=values)


def test_the_handshake_keeps_a_bounded_set_of_reports():
    node = Announcer()
    matches = MatchAnnouncer(node)
    for i in range(10 * MAX_REPORTS):
        node.callback(_report(f'n{i}'))
    assert len(matches.reports) == MAX_REPORTS
    node.callback(_report('n0', 1, '7'))                # a kept name is still updated
    assert matches.reports['n0'] == {'/t0': 7}
    for bad in (_report('n1', 1, '²'), _report('n1', 1, '-1'), _report('n1', 1000)):
        node.callback(bad)
    assert matches.reports['n1'] == {'/t0': 1}          # refused, the last good one kept
    wanted = MatchAnnouncer(node)
    wanted.wanted = {'controller'}
    for i in range(100):
        node.callback(_report(f'stranger{i}'))
    node.callback(_report('controller', 3, '2'))
    assert wanted.reports == {'controller': {'/t0': 2, '/t1': 2, '/t2': 2}}


@pytest.mark.timeout(120)
def test_the_monitor_counts_a_foreign_flood_and_keeps_its_first_messages(ros_domain, tmp_path):
    from pnac_ros.config.regions import load_safe_region
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    key = GainsKey.from_file(create_key_file(tmp_path / 'gains.key'))
    sent = 3 * FOREIGN_KEPT
    with GraphContext(ros_domain) as context:
        monitor = MonitorNode(region, 1, key=key, context=context)
        stranger = Node('stranger', context=context)
        pub = stranger.create_publisher(Float64MultiArray, 'pnac/gains', qos.LATCHED_LOG)
        spinner = Spinner(context, [monitor, stranger])
        try:
            spinner.wait_for(lambda: pub.get_subscription_count() >= 1, 30, 'the monitor')
            big = [1.0] * 100_000
            for i in range(sent):
                pub.publish(messages.array_message(big, f'gains episode={i} seq={i + 1} mac='
                                                   + 'ab' * 32))
                if i % 25 == 24:        # in bursts the reader's queue holds (no drop)
                    spinner.wait_for(lambda n=i + 1: monitor.foreign_count == n, 30,
                                     f'foreign message {i + 1} to arrive')
        finally:
            spinner.close()
        assert monitor.foreign_count == sent and monitor.handled == sent
        assert len(monitor.foreign) == FOREIGN_KEPT and not monitor.gains
        assert all(len(values) == 64 for _, values, _ in monitor.foreign)
        listed = monitor.all_messages()['foreign_gains']
        assert len(listed) == FOREIGN_KEPT and not any(row['inside'] for row in listed)


@pytest.mark.timeout(120)
def test_a_named_topic_outside_the_graph_is_recorded_in_its_type_and_a_mixed_one_not(
        ros_domain, tmp_path):
    import time

    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory
    bag = tmp_path / 'named.mcap'
    named = ['/clock', '/user/joint_trajectory', '/user/mixed']
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as rec_ctx, \
            GraphContext(ros_domain) as other, GraphContext(ros_domain) as third:
        recorder = RecorderNode(context=rec_ctx, parameter_overrides=[
            Parameter('bag', value=str(bag)), Parameter('record_topics', value=named),
            Parameter('params_file', value=str(CONFIG / 'ubot.yaml'))])
        user, another = Node('user', context=other), Node('another', context=third)
        trajectory = user.create_publisher(JointTrajectory, '/user/joint_trajectory', 10)
        # (a participant holds one type per topic: the second type from another one)
        mixed = [user.create_publisher(Float64MultiArray, '/user/mixed', 10),
                 another.create_publisher(String, '/user/mixed', 10)]
        unnamed = user.create_publisher(JointTrajectory, '/user/other', 10)
        # the recorder looks at a topic's writers when it is spun: once it knows both
        end = time.monotonic() + 30
        while len({i.topic_type for i in recorder.get_publishers_info_by_topic(
                '/user/mixed')}) < 2:
            assert time.monotonic() < end, "the recorder's graph lacks a /user/mixed writer"
            time.sleep(0.02)
        spinner = Spinner(rec_ctx, [recorder])
        try:
            spinner.wait_for(lambda: trajectory.get_subscription_count() > 0, 30,
                             'the recorder to read /user/joint_trajectory')
            spinner.wait_for(lambda: '/user/mixed' in recorder.refused, 30,
                             'the recorder to refuse /user/mixed (two types)')
            trajectory.publish(JointTrajectory(joint_names=['a', 'b']))
            spinner.wait_for(lambda: '/user/joint_trajectory' in recorder.bag.channels, 30,
                             'the trajectory in the bag')
            assert recorder.subscriptions_by_topic['/user/joint_trajectory'][0] == \
                'trajectory_msgs/msg/JointTrajectory'
            assert '/user/mixed' not in recorder.subscriptions_by_topic
            assert '/user/other' not in recorder.subscriptions_by_topic
            assert mixed[0].get_subscription_count() == unnamed.get_subscription_count() == 0
        finally:
            spinner.close()
            user.destroy_node()
            another.destroy_node()
            recorder.destroy_node()
    contents = read_bag(bag, topics=['/user/joint_trajectory'])
    assert len(contents.messages) == 1
