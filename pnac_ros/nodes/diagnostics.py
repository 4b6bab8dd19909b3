"""
Per-node status on /diagnostics (diagnostic_msgs/DiagnosticArray), without diagnostic_updater.

A node gives ``Reporter`` a function returning (level, message, values); the reporter
publishes it every ``period`` seconds of wall-clock time (sim time may run much faster or
stop) and on demand (``report``), stamped with the node's clock. A node's callback
exceptions (see pnac_ros.nodes.runner.GraphNode) turn the next report into ERROR and are
counted. Levels are the names 'OK', 'WARN', 'ERROR', 'STALE' (in rclpy
``DiagnosticStatus.OK`` and friends are bytes).
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from pnac_ros.wire import qos
from pnac_ros.wire.diagnostics import level_name, LEVELS, status_values
from rclpy.clock import Clock, ClockType

__all__ = ['LEVELS', 'Reporter', 'level_name', 'status_values']  # three from pnac_ros.wire


def _text(value):
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_text(v) for v in value) + ']'
    return str(value)


class Reporter:
    """Publish one DiagnosticStatus named 'pnac_ros/<node>' periodically and on demand."""

    def __init__(self, node, diagnose, period, hardware_id=''):
        self.node, self.diagnose, self.hardware_id = node, diagnose, hardware_id
        self.name = f'pnac_ros/{node.get_name()}'
        self.publisher = node.create_publisher(DiagnosticArray, '/diagnostics',
                                               qos.DIAGNOSTICS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = node.create_timer(period, self.report, clock=self._steady)
        self._count, self._time, self._errors = 0, time.monotonic(), 0

    def set_period(self, period):
        """Change the reporting period (seconds of wall-clock time)."""
        self.timer.cancel()
        self.node.destroy_timer(self.timer)
        self.timer = self.node.create_timer(period, self.report, clock=self._steady)

    def rate(self, count):
        """Return events per wall-clock second since the previous call (count: a total)."""
        now = time.monotonic()
        rate = (count - self._count) / max(now - self._time, 1e-9)
        self._count, self._time = count, now
        return rate

    def report(self, level=None, message=None, values=None):
        """Publish the node's status now; explicit arguments override ``diagnose()``."""
        if level is None:
            level, message, values = self.diagnose()
            errors = getattr(self.node, 'callback_errors', 0)
            if errors:
                values = dict(values, **{'callback exceptions': errors})
            if errors > self._errors:       # new ones since the last report
                level = 'ERROR'
                message = f'exception in a callback: {self.node.last_callback_error}'
            self._errors = errors
            scheduling = getattr(self.node, 'scheduling', None)
            if scheduling is not None:
                values = dict(values, scheduling=scheduling.describe())
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(
            level=LEVELS[level], name=self.name, message=message,
            hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])]
        self.publisher.publish(msg)
