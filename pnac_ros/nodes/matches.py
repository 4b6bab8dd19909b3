"""
The reader side of the start-up handshake: which writers each node's readers have matched.

A writer counts a reader as matched (``get_subscription_count``) when it has discovered the
reader; the reader may discover the writer later, and a volatile reader drops what the
writer sent before that (a bag then misses the first /pnac/step messages of a run). So
every graph node announces, on ``/pnac/matched`` (diagnostic_msgs/DiagnosticStatus, one
latched sample per node: ``name`` the node's name, ``values`` topic -> number of writers
its reader on that topic has matched), and announces again whenever a count changes. The
simulator starts only when each node it waits for that announces has reported, for each
of the simulator's own per-step topics, at least as many matched writers as the graph
holds (``unmatched``). Which nodes announce is read from the graph's *readers*: every
announcing node reads /pnac/matched too (the reports of the others), with a reader created
before any of its other readers, and a participant's readers are discovered in the order
they were created; so a node whose /pnac/step reader the simulator sees is known to
announce (its writers are discovered on another channel, in no fixed order with those).
"""

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from pnac_ros.wire import qos
from rclpy.clock import Clock, ClockType

__all__ = ['MATCHED_TOPIC', 'MatchAnnouncer', 'unmatched']

MATCHED_TOPIC = '/pnac/matched'
PERIOD = 0.05           # seconds between checks of the counts (sent only when they change)
MAX_REPORTS, MAX_TOPICS = 64, 64


class MatchAnnouncer:
    """Publish the matched-writer count of every reader of `node`; keep the others' reports."""

    def __init__(self, node):
        self.node, self.readers, self.sent, self.reports = node, {}, None, {}
        self.wanted = None          # the node names whose reports are kept (None: any)
        # First: the reader that tells the graph this node announces (see the docstring).
        node.create_subscription(DiagnosticStatus, MATCHED_TOPIC, self._on_report,
                                 qos.LATCHED_LOG)
        self.pub = node.create_publisher(DiagnosticStatus, MATCHED_TOPIC, qos.LATCHED)
        node.create_timer(PERIOD, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def add(self, subscription):
        """Count `subscription`'s matched writers from now on."""
        self.readers.setdefault(subscription.topic_name, []).append(subscription)

    def counts(self):
        """Return {topic: matched writers} (the smallest over a topic's readers)."""
        return {topic: min(s.get_publisher_count() for s in subs)
                for topic, subs in self.readers.items()}

    def check(self):
        """Publish the counts if they differ from the last ones sent."""
        counts = self.counts()
        if counts != self.sent:
            self.sent = counts
            self.pub.publish(DiagnosticStatus(
                name=self.node.get_name(), message='matched writers per topic',
                values=[KeyValue(key=t, value=str(n)) for t, n in sorted(counts.items())]))

    def _on_report(self, msg):
        # Kept only for the nodes asked about (`wanted`, when set) and at most MAX_REPORTS
        # names of at most MAX_TOPICS topics: anyone can publish here with any name.
        if self.wanted is not None and msg.name not in self.wanted:
            return
        full = msg.name not in self.reports and len(self.reports) >= MAX_REPORTS
        if full or len(msg.values) > MAX_TOPICS:
            return
        counts = {}
        for kv in msg.values:
            if not (kv.value.isascii() and kv.value.isdigit()):
                return          # not an announcer's report: ignored
            counts[kv.key] = int(kv.value)
        self.reports[msg.name] = counts


def unmatched(node, reports, names, topics):
    """
    Return what keeps the nodes `names` from having matched the writers of `topics`.

    Only nodes with a /pnac/matched reader in the graph are asked; each must have reported
    (`reports`: name -> {topic: count}), and for every one of `topics` it reads, have
    matched as many writers as the graph of `node` holds on that topic.
    """
    announcing = {i.node_name for i in node.get_subscriptions_info_by_topic(MATCHED_TOPIC)}
    missing = []
    for name in names:
        if name not in announcing:
            continue
        counts = reports.get(name)
        if counts is None:
            missing.append(f"{name}'s report on {MATCHED_TOPIC}")
            continue
        for topic in topics:
            known = len(node.get_publishers_info_by_topic(topic))
            if topic in counts and counts[topic] < known:
                missing.append(f"{name}'s reader on {topic} matched with {known} writers "
                               f'(has {counts[topic]})')
    return missing
