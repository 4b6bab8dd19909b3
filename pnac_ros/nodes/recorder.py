"""
The recorder node: every pnac topic, /joint_states, /clock and /diagnostics into one MCAP bag.

Messages are taken serialized (raw subscriptions, nothing is decoded) and written with their
receive time. A topic's channel is created at its first message, with the offered QoS of
its publishers at that moment (``offered_qos_profiles``, rosbag2's format). The bag starts
with the metadata records ``pnac_safe_region`` and ``pnac_run`` (pnac_ros.bags.metadata),
read from the same parameter file as the other nodes (``params_file``, else the
``--params-file`` of the command line) with this node's task, seed, trial, algorithm and
gate. Gains, applied gains and the safe region are flushed to the file as they arrive, and
everything else at least once a second, so a recorder killed with SIGKILL leaves a bag
whose readable part can be audited; SIGINT and SIGTERM close the bag properly. What it
records is an allow-list: ``record_topics`` and the graph's topics (pnac_ros.wire.topics,
not /pnac/matched, the start-up handshake); one of them that gets its first publisher later
(/pnac/hold) is picked up within a second, and a named topic outside the graph's (a
controller's ``~/joint_trajectory``) once it has a publisher, in the type it offers. A
topic anyone else creates, under /pnac/ or not, is never recorded, so a stranger cannot
fill the disk by making topics. Each gains
message of the learner, once written and flushed, is acknowledged on /pnac/recorded
(``recorded seq=S``; with ``gains_key_file`` only the learner's own, verified, and the
answer signed): the learner sends its next gains once the bag has the previous ones.
"""

import sys
import time

from pnac_ros.bags import metadata, qos_yaml
from pnac_ros.bags.writer import BagWriter
from pnac_ros.config.params import load_parameters
from pnac_ros.config.regions import ConfigError
from pnac_ros.config.run_config import load_region
from pnac_ros.nodes.diagnostics import Reporter
from pnac_ros.nodes.gate import node_key
from pnac_ros.nodes.loop_guard import MAX_VALUES
from pnac_ros.nodes.matches import MATCHED_TOPIC
from pnac_ros.nodes.parameters import declare_parameters
from pnac_ros.nodes.runner import GraphNode, run_node
from pnac_ros.wire import messages, qos
from pnac_ros.wire.qos import adapted
from pnac_ros.wire.rclpy_tools import take_queued
from pnac_ros.wire.serialized import array_from_bytes
from pnac_ros.wire.tags import seq_of
from pnac_ros.wire.topics import FLOAT64_MULTI_ARRAY, TOPICS
from pnac_ros.wire.type_names import message_class, TOPIC_TYPES
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Float64MultiArray

__all__ = ['RecorderNode', 'main']

LATCHED_TOPICS = ('/pnac/gains', '/pnac/applied_gains', '/pnac/safe_region', '/pnac/operator')
FLUSHED_TOPICS = LATCHED_TOPICS


def params_file_from_argv(argv):
    """Return the last ``--params-file FILE`` of a command line, or ''."""
    found = ''
    for i, arg in enumerate(argv[:-1]):
        if arg == '--params-file':
            found = argv[i + 1]
    return found


class RecorderNode(GraphNode):
    """Record the run's topics into an MCAP bag with its safe region and settings."""

    ROLE = 'recorder'
    # Stopped after the other nodes, which wait (bounded) until their last messages are
    # acknowledged, so those are in its readers' queues: it takes them until every queue
    # is empty (drained), at most DRAIN_SECONDS (under load it lagged hundreds of
    # /joint_states behind, and a fixed 0.5 s lost them).
    DRAIN_SECONDS = 5.0
    DRAIN_PASS_SECONDS = 1.0    # one pass of drained() (a stranger still flooding a topic)

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        self.p = p = declare_parameters(self, self.ROLE, self._on_parameter)
        if not p['bag']:
            raise ConfigError('recorder: bag: required (the MCAP file to write)')
        run = self._run_parameters()
        spec, region, theta0 = load_region(run)
        try:
            self.bag = BagWriter(p['bag'])
        except OSError as exc:
            raise ConfigError(f'recorder: bag: {exc}') from None
        self.bag.add_metadata(metadata.SAFE_REGION, metadata.safe_region_record(region, theta0))
        self.bag.add_metadata(metadata.RUN, metadata.run_record(run, region, spec.source))
        self.key = node_key(self, 'any gains message on /pnac/gains is acknowledged as '
                                  "the learner's", spec, region)
        self.acks = self.create_publisher(Float64MultiArray, 'pnac/recorded', qos.RECORDED)
        self.subscriptions_by_topic, self.messages, self.last_flush = {}, 0, time.monotonic()
        # The graph's topics not named in record_topics: subscribed once they have a writer.
        named = [self.resolve_topic_name(t) for t in p['record_topics']]
        contract = {t.name for t in TOPICS}
        self.later = contract - {MATCHED_TOPIC} - set(named)
        # A named topic outside the contract (a controller's trajectory topic): its type is
        # its publishers', as rosbag2 takes it, once it has one.
        self.discovered = {t for t in named if t not in contract}
        self.refused: set[str] = set()      # discovered topics not recordable: said once
        for topic in named:
            if topic in contract:
                self._subscribe(topic, TOPIC_TYPES.get(topic, FLOAT64_MULTI_ARRAY))
        self.create_timer(1.0, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.reporter = Reporter(self, self._diagnose, p['diagnostics_period'], p['task'])
        self.get_logger().info(f'recording {len(self.subscriptions_by_topic)} topics to '
                               f'{self.bag.path}')

    def _run_parameters(self):
        """Return the run nodes' parameters: the shared file plus this node's overrides."""
        given = getattr(self, '_parameter_overrides', {}) or {}
        overrides = {k: self.p[k] for k in ('task', 'task_file', 'seed', 'trial', 'algorithm',
                                            'gate', 'safe_region_file', 'run_id') if k in given}
        path = self.p['params_file'] or params_file_from_argv(sys.argv)
        if not path:
            raise ConfigError('recorder: params_file: required (or --params-file): the '
                              "run's parameter file, for the bag's metadata")
        return load_parameters(path, overrides=overrides)

    def _on_parameter(self, name, value):
        if name == 'diagnostics_period':
            self.reporter.set_period(value)

    def _subscribe(self, topic, type_name):
        topic = self.resolve_topic_name(topic)
        if topic in self.subscriptions_by_topic:
            return
        try:
            cls = message_class(type_name)
        except ValueError as exc:
            self.get_logger().warning(f'not recording {topic}: {exc}')
            return
        # The latched topics: reliable and transient local whoever publishes now, so that
        # the latest sample of a writer that appears later is received too.
        qos = adapted([] if topic in LATCHED_TOPICS else
                      self.get_publishers_info_by_topic(topic), topic in LATCHED_TOPICS)
        self.subscriptions_by_topic[topic] = (type_name, self.create_subscription(
            cls, topic, lambda data, t=topic: self._on_message(t, data), qos, raw=True))

    def _on_message(self, topic, data):
        if self.bag.closed:
            return
        if topic not in self.bag.channels:
            infos = self.get_publishers_info_by_topic(topic)
            hashes = {str(i.topic_type_hash) for i in infos}
            self.bag.channel(topic, self.subscriptions_by_topic[topic][0],
                             qos_yaml.encode([i.qos_profile for i in infos]),
                             hashes.pop() if len(hashes) == 1 else '')
            self.reporter.report()          # tells bringup which topics have arrived
        self.bag.write(topic, data, time.time_ns())
        self.messages += 1
        if topic in FLUSHED_TOPICS:
            self.bag.flush()
            self.last_flush = time.monotonic()
        if topic == '/pnac/gains':
            self._acknowledge(data)

    def _acknowledge(self, data):
        """Tell the learner that its gains message `data` (serialized) is in the bag."""
        try:
            label, values = array_from_bytes(data)      # a view: nothing copied
        except ValueError:
            return                  # not a Float64MultiArray: recorded, not acknowledged
        seq = seq_of(label)
        if not seq or len(values) > MAX_VALUES or (
                self.key is not None and not self.key.verify(label, values, 'gains')):
            return
        answer = messages.tag('recorded', seq=seq)
        if self.key is not None:
            answer = self.key.sign(answer, ())
        self.acks.publish(messages.array_message((), answer))

    def _tick(self):
        if self.bag.closed:
            return
        if time.monotonic() - self.last_flush >= 1.0:
            self.bag.flush()
            self.last_flush = time.monotonic()
        for topic in sorted(self.later - set(self.subscriptions_by_topic)):
            if self.get_publishers_info_by_topic(topic):
                self._subscribe(topic, TOPIC_TYPES.get(topic, FLOAT64_MULTI_ARRAY))
        for topic in sorted(self.discovered - set(self.subscriptions_by_topic) - self.refused):
            types = {i.topic_type for i in self.get_publishers_info_by_topic(topic)}
            if len(types) == 1:
                self._subscribe(topic, types.pop())
                if topic not in self.subscriptions_by_topic:
                    self.refused.add(topic)         # its type is not installed: said once
            elif len(types) > 1:
                self.refused.add(topic)
                self.get_logger().warning(f'not recording {topic}: its publishers offer '
                                          f'{" and ".join(sorted(types))}')

    def _diagnose(self):
        values = {'bag': str(self.bag.path), 'messages': self.messages,
                  'topics recorded': ' '.join(sorted(self.bag.channels))}
        return 'OK', 'recording', values

    def drained(self):
        """
        Take every message still queued, topic by topic; True once a pass finds none (runner).

        A message in a reader's queue has been acknowledged to its writer, and the writers
        stopped before this node wait for those acknowledgements: an empty queue after
        they are gone means nothing acknowledged is left to record.
        """
        end = time.monotonic() + self.DRAIN_PASS_SECONDS      # a stranger's flood: bounded
        return take_queued([sub for _, sub in list(self.subscriptions_by_topic.values())],
                           stop=lambda: self.bag.closed or time.monotonic() > end) == 0

    def destroy_node(self):
        """Close the bag (summary, statistics), then destroy the node."""
        self.bag.close()
        self.get_logger().info(f'closed {self.bag.path}: {self.messages} messages on '
                               f'{len(self.bag.channels)} topics')
        super().destroy_node()


def main(args=None):
    """Run the recorder node (console script `recorder`)."""
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
