"""
The live Foxglove view: a Foxglove WebSocket server (foxglove-sdk) fed from the ROS graph.

Channels, JSON-encoded with a JSON schema each:

- ``/pnac/gains`` and ``/pnac/applied_gains``: ``{"tag", "episode", "values": [...],
  "gains": {name: value}}`` for every gains message (episode -1 when the tag has none);
- ``/pnac/returns``: ``{"episode", "return", "steps", "fell"}`` at every episode end,
  summed from /pnac/step;
- ``/pnac/margins``: ``{"min_margin", "inside", "rows": [{"label", "margin"}]}`` of the
  applied gains against the safe region (margin b_i - A_i theta, >= 0 inside);
- ``/pnac/safe_region``: ``{"gain_names", "A", "b", "labels"}``;
- ``/diagnostics``: ``{"status": [{"name", "level", "message", "values"}]}``.

The safe region comes from the run's configuration (names and row labels) or, without
one, from /pnac/safe_region (gains named g0, g1, ...). It and the latest margins are sent
again every ``period`` seconds, so a Foxglove client that connects late has them too.
"""

from diagnostic_msgs.msg import DiagnosticArray
import foxglove
import numpy as np
from pnac_ros.core import SafeRegion
from pnac_ros.wire import messages, qos
from pnac_ros.wire.diagnostics import level_name, status_values
from pnac_ros.wire.episodes import EpisodeReturn
from pnac_ros.wire.gains_auth import split_mac
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['CHANNELS', 'FoxgloveBridge']

_NUM, _INT, _STR = {'type': 'number'}, {'type': 'integer'}, {'type': 'string'}
_GAINS = {'type': 'object', 'properties': {
    'tag': _STR, 'episode': _INT, 'values': {'type': 'array', 'items': _NUM},
    'gains': {'type': 'object', 'additionalProperties': _NUM}}}
CHANNELS = {
    '/pnac/gains': _GAINS, '/pnac/applied_gains': _GAINS,
    '/pnac/returns': {'type': 'object', 'properties': {
        'episode': _INT, 'return': _NUM, 'steps': _INT, 'fell': {'type': 'boolean'}}},
    '/pnac/margins': {'type': 'object', 'properties': {
        'min_margin': _NUM, 'inside': {'type': 'boolean'}, 'rows': {
            'type': 'array', 'items': {'type': 'object', 'properties': {
                'label': _STR, 'margin': _NUM}}}}},
    '/pnac/safe_region': {'type': 'object', 'properties': {
        'gain_names': {'type': 'array', 'items': _STR},
        'A': {'type': 'array', 'items': {'type': 'array', 'items': _NUM}},
        'b': {'type': 'array', 'items': _NUM}, 'labels': {'type': 'array', 'items': _STR}}},
    '/diagnostics': {'type': 'object', 'properties': {'status': {'type': 'array'}}},
}


class FoxgloveBridge(Node):
    """Subscribe to the pnac topics; serve them on a Foxglove WebSocket."""

    def __init__(self, region=None, port=8765, host='127.0.0.1', period=1.0, **kwargs):
        super().__init__('foxglove', **kwargs)
        self.region = region
        self.fox = foxglove.Context()
        self.channels = {topic: foxglove.Channel(topic, schema=schema, message_encoding='json',
                                                 context=self.fox)
                         for topic, schema in CHANNELS.items()}
        self.server = foxglove.start_server(name='pnac_ros', host=host, port=port,
                                            context=self.fox)
        self.port = self.server.port
        self.sent = dict.fromkeys(CHANNELS, 0)
        self.decoder, self.episode, self.margins = messages.StepDecoder(), EpisodeReturn(), None
        for topic, cb in (('pnac/gains', self._on_gains),
                          ('pnac/applied_gains', self._on_applied)):
            self.create_subscription(Float64MultiArray, topic, cb, qos.LATCHED_LOG)
        self.create_subscription(Float64MultiArray, 'pnac/safe_region', self._on_region,
                                 qos.LATCHED)
        self.create_subscription(JointState, 'pnac/step', self._on_step, qos.STEP)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 qos.DIAGNOSTICS)
        self.create_timer(period, self._repeat)
        self.get_logger().info(f'Foxglove WebSocket on ws://{host}:{self.port}')

    def _log(self, topic, message):
        self.channels[topic].log(message)
        self.sent[topic] += 1

    def _names(self, n):
        if self.region is not None and self.region.n == n:
            return list(self.region.gain_names)
        return [f'g{i}' for i in range(n)]

    def _gains(self, topic, msg):
        values = np.array(msg.data, dtype=float)
        label = split_mac(messages.label_of(msg))[0]
        fields = messages.parse_tag(msg)[1]
        self._log(topic, {'tag': label, 'episode': fields.get('episode', -1),
                          'values': values.tolist(),
                          'gains': dict(zip(self._names(len(values)), values.tolist()))})
        return values

    def _on_gains(self, msg):
        self._gains('/pnac/gains', msg)

    def _on_applied(self, msg):
        theta = self._gains('/pnac/applied_gains', msg)
        if self.region is not None and theta.shape == (self.region.n,):
            m = self.region.margins(theta) if np.all(np.isfinite(theta)) else \
                np.full(len(self.region.b), -np.inf)
            self.margins = {'min_margin': float(np.min(m)), 'inside': bool(np.all(m >= 0)),
                            'rows': [{'label': label, 'margin': float(v)}
                                     for label, v in zip(self.region.row_labels, m)]}
            self._log('/pnac/margins', self.margins)

    def _on_region(self, msg):
        if self.region is None:
            try:
                A, b = messages.region_from_message(msg)
            except ValueError:
                return                  # not the controller's region (an unsigned topic)
            self.region = SafeRegion(A, b, gain_names=self._names(A.shape[1]),
                                     source='/pnac/safe_region')
            self._send_region()

    def _send_region(self):
        r = self.region
        self._log('/pnac/safe_region', {'gain_names': list(r.gain_names),
                                        'A': r.A.tolist(), 'b': r.b.tolist(),
                                        'labels': list(r.row_labels)})

    def _on_step(self, msg):
        try:
            rec = self.decoder.decode(msg)
        except ValueError:
            return
        ret = self.episode.add(rec)
        if ret is not None:
            self._log('/pnac/returns', {'episode': rec.episode, 'return': ret,
                                        'steps': rec.step, 'fell': bool(rec.fell)})

    def _on_diagnostics(self, msg):
        self._log('/diagnostics', {'status': [
            {'name': s.name, 'level': level_name(s.level), 'message': s.message,
             'values': status_values(s)} for s in msg.status]})

    def _repeat(self):
        if self.region is not None:
            self._send_region()
        if self.margins is not None:
            self._log('/pnac/margins', self.margins)

    def destroy_node(self):
        """Stop the WebSocket server, then destroy the node."""
        self.server.stop()
        super().destroy_node()
