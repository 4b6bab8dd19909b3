"""
The node behind `pnac monitor`: every topic's type and rate, and the pnac run's state.

Four times a second it discovers the graph's topics and subscribes to each new one that has a
publisher (serialized messages, QoS adapted to the publishers so that it matches every
one of them and receives latched messages). Rates are
measured like ``ros2 topic hz``: messages received in the last ``window`` seconds over the
time they span. /pnac/gains, /pnac/applied_gains, /pnac/safe_region, /pnac/step and
/diagnostics are also decoded: the latest published and applied gains with their tags and
safety margins (min of b - A theta over the region's rows, from /pnac/safe_region or a
region given by the user), the episode, its running return (``whole`` once an episode
was watched from its first step) and the return of the last episode watched whole, and
the latest level and message of every diagnostic status.
"""

from collections import deque
import time

import numpy as np
from pnac_ros.wire import messages
from pnac_ros.wire.diagnostics import level_name
from pnac_ros.wire.qos import adapted
from pnac_ros.wire.type_names import message_class
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy
from rclpy.serialization import deserialize_message

__all__ = ['GraphView']

_DECODED = {'/pnac/gains', '/pnac/applied_gains', '/pnac/safe_region', '/pnac/step',
            '/diagnostics'}


class _Topic:
    def __init__(self, name, type_name, cls):
        self.name, self.type_name, self.cls = name, type_name, cls
        self.count, self.times = 0, deque(maxlen=10000)


class GraphView(Node):
    """Watch the graph; ``snapshot()`` returns its state as a JSON-ready dict."""

    def __init__(self, window=2.0, region=None, **kwargs):
        super().__init__('pnac_monitor', **kwargs)
        self.window, self.topics, self.started = window, {}, time.monotonic()
        self.region = None if region is None else (region.A, region.b)
        self.region_source = 'user' if region is not None else None
        self.gains, self.applied, self.diagnostics = None, None, {}
        self.episode = {'episode': None, 'step': None, 'return_so_far': 0.0,
                        'whole': False, 'last_return': None, 'last_episode': None,
                        'episodes_finished': 0}
        self.decoder = messages.StepDecoder()
        self.create_timer(0.25, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    def discover(self):
        """Subscribe to every topic of the graph not yet watched."""
        for name, types in self.get_topic_names_and_types():
            publishers = self.get_publishers_info_by_topic(name)
            if name in self.topics or not types or not publishers:
                continue            # no publisher discovered yet: its QoS is not known
            try:
                cls = message_class(types[0])
            except ValueError:
                continue
            topic = self.topics[name] = _Topic(name, types[0], cls)
            qos = adapted(publishers, history=HistoryPolicy.KEEP_LAST, depth=1000)
            self.create_subscription(cls, name, lambda data, t=topic: self._on_message(t, data),
                                     qos, raw=True)

    def watching(self, prefix='/pnac/'):
        """Return True once a topic whose name starts with `prefix` is subscribed to."""
        return any(name.startswith(prefix) for name in self.topics)

    def _on_message(self, topic, data):
        topic.count += 1
        topic.times.append(time.monotonic())
        if topic.name in _DECODED:
            try:
                getattr(self, '_on_' + topic.name.rsplit('/', 1)[-1])(
                    deserialize_message(data, topic.cls))
            except (ValueError, KeyError, IndexError, AttributeError):
                pass        # a message that does not have the pnac layout: counted only

    def _on_gains(self, msg):
        self.gains = self._gains(msg)

    def _on_applied_gains(self, msg):
        self.applied = self._gains(msg)

    def _gains(self, msg):
        return {'tag': messages.label_of(msg),
                'values': list(msg.data), 'received': time.time()}

    def _on_safe_region(self, msg):
        if self.region_source != 'user':
            try:
                self.region = messages.region_from_message(msg)
            except ValueError:
                return                  # not the controller's region: the view keeps its own
            self.region_source = '/pnac/safe_region'

    def _on_step(self, msg):
        rec, ep = self.decoder.decode(msg), self.episode
        if (rec.episode, rec.step) == (ep['episode'], ep['step']):
            return                          # published again (a lost sample, a new reader)
        ep.update(episode=rec.episode, step=rec.step)
        if not rec.has_action:
            ep.update(return_so_far=0.0, whole=True)
            return
        ep['return_so_far'] += rec.reward
        if rec.final and ep['whole']:       # only episodes watched from their first step
            ep.update(last_return=ep['return_so_far'], last_episode=rec.episode,
                      episodes_finished=ep['episodes_finished'] + 1)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            self.diagnostics[status.name] = {'level': level_name(status.level),
                                             'message': status.message}

    def _margin(self, gains):
        if gains is None or self.region is None:
            return None
        A, b = self.region
        theta = np.array(gains['values'], dtype=float)
        if theta.shape != (A.shape[1],) or not np.all(np.isfinite(theta)):
            return {'margin': None, 'inside': False}
        margin = float(np.min(b - A @ theta))
        return {'margin': margin, 'inside': margin >= 0.0}

    def _rate(self, topic, now):
        recent = [t for t in topic.times if t >= now - self.window]
        if len(recent) < 2:
            return 0.0 if not recent else None
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-9)

    def snapshot(self):
        """Return the graph's state now (see the module docstring)."""
        now = time.monotonic()
        topics = [{'name': t.name, 'type': t.type_name, 'messages': t.count,
                   'rate_hz': self._rate(t, now),
                   'publishers': self.count_publishers(t.name)}
                  for t in sorted(self.topics.values(), key=lambda t: t.name)]
        gains = {}
        for key, value in (('published', self.gains), ('applied', self.applied)):
            gains[key] = None if value is None else dict(value, **(self._margin(value) or {}))
        return {'time': time.time(), 'watched_seconds': now - self.started,
                'window_seconds': self.window, 'nodes': sorted(self.get_node_names()),
                'topics': topics, 'gains': gains, 'region_source': self.region_source,
                'episode': dict(self.episode), 'diagnostics': dict(self.diagnostics)}
