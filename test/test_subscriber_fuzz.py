"""
Every subscriber of every node fed hostile messages: no node crashes, stalls or grows.

With authentication on (one key for the run), each node's own subscriptions (states,
commands, gains, applied gains, hold, operator requests, diagnostics, the region) get
malformed, oversized and non-ASCII messages straight into their callbacks: random bytes
for those that read bytes, otherwise messages of their type with hostile tags, frame ids,
names and values (non-ASCII, unicode digits, codes of the wrong form, 600-character tags,
5,000 values, NaN), then 1,000 distinct names and tags each. Checked: no callback raises
(or reaches a node's callback guard), none takes longer than a second (the old 2 s
busy-wait before the first command would fail here), nothing a stranger sends is taken
(every message is foreign: nothing signed) and every container a node keeps stays at most
MAX_KEPT long.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from graph_helpers import CONFIG, GraphContext
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
from pnac_ros.wire import messages
from pnac_ros.wire.gains_auth import create_key_file
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

MAX_KEPT = 200
SKIPPED = ('/clock', '/parameter_events')       # rclpy's own readers, not the node's
hostile = st.one_of(st.text(max_size=40), st.sampled_from([
    'seq=\u00b2', 'gains episode=1 seq=\u0661', 'mac=' + '\u00e9' * 64, 'x' * 600, '\x00',
    'command episode=0 step=1 mac=' + 'ab' * 32, 'hold seq=5 mac=' + 'AB' * 32,
    'applied episode=1000000000 seq=1', 'operator action=0 seq=1', 'step mac=' + '00' * 32,
    'gains episode=1 seq=99999999999999999999999 mac=' + 'ab' * 32]))
floats = st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=40)
sizes = st.sampled_from([0, 1, 2, 6, 13, 5000])


def _array(label, values, size):
    data = values if size < 5000 else [1.0] * size
    return messages.array_message(np.array(data, dtype=float), label)


def _joint_state(label, values, names):
    msg = JointState()
    msg.header.frame_id = label
    msg.name, msg.position = names, [float(v) for v in values]
    return msg


def _diagnostics(label, names):
    return DiagnosticStatus(level=DiagnosticStatus.ERROR, name=label, message=label,
                            hardware_id=label,
                            values=[KeyValue(key=n, value=label) for n in names])


@st.composite
def hostile_message(draw, msg_type, raw):
    """Draw a message for a subscription of `msg_type` (its bytes if `raw`)."""
    if raw and draw(st.booleans()):
        return draw(st.binary(max_size=300))
    label, values = draw(hostile), draw(floats)
    names = draw(st.lists(hostile, max_size=5))
    if msg_type is Float64MultiArray:
        msg = _array(label, values, draw(sizes))
    elif msg_type is JointState:
        msg = _joint_state(label, values, names)
    elif msg_type is DiagnosticArray:
        msg = DiagnosticArray(status=[_diagnostics(n or label, names) for n in names or [label]])
    elif msg_type is DiagnosticStatus:
        msg = _diagnostics(label, names)
    else:
        msg = msg_type()
    return serialize_message(msg) if raw else msg


def _containers(node):
    """Yield (name, length) of the lists, dicts, sets, deques a node (and its parts) keep."""
    seen = set()

    def walk(obj, prefix, depth):
        if id(obj) in seen or depth > 2:
            return
        seen.add(id(obj))
        for name, value in vars(obj).items():
            if isinstance(value, (list, dict, set, tuple)) or type(value).__name__ == 'deque':
                if not isinstance(value, tuple):
                    yield f'{prefix}{name}', len(value)
            elif type(value).__module__.startswith('pnac_ros') and hasattr(value, '__dict__'):
                yield from walk(value, f'{prefix}{name}.', depth + 1)
    yield from walk(node, '', 0)


def _nodes(context, key_path):
    from pnac_ros.config.regions import load_safe_region
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.nodes.learner import LearnerNode
    from pnac_ros.nodes.monitor import MonitorNode
    from pnac_ros.nodes.simulator import SimulatorNode
    from pnac_ros.wire.gains_auth import GainsKey
    keyed = [Parameter('gains_key_file', value=str(key_path)),
             Parameter('run_id', value='fuzz')]
    region, _ = load_safe_region('ubot_safe_region.yaml')
    nodes = [cls(context=context, parameter_overrides=keyed)
             for cls in (ControllerNode, LearnerNode, SimulatorNode)]
    key = nodes[0].gate.key
    nodes.append(MonitorNode(region, 3, lambda *a: None, lambda *a: None,
                             key=GainsKey.from_file(key_path).bound(key.binding),
                             context=context))
    return nodes


@pytest.mark.timeout(300)
def test_every_subscriber_takes_hostile_input_without_crash_stall_or_growth(ros_domain,
                                                                            tmp_path):
    key_path = create_key_file(tmp_path / 'gains.key')
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        nodes = _nodes(context, key_path)
        try:
            subs = [(node, sub) for node in nodes for sub in node.subscriptions
                    if sub.topic_name not in SKIPPED]
            topics = {(type(n).__name__, s.topic_name) for n, s in subs}
            assert {('ControllerNode', '/pnac/step'), ('ControllerNode', '/pnac/gains'),
                    ('LearnerNode', '/pnac/hold'), ('LearnerNode', '/pnac/operator_request'),
                    ('SimulatorNode', '/pnac/command'), ('SimulatorNode', '/pnac/applied_gains'),
                    ('MonitorNode', '/diagnostics')} <= topics, topics
            fed, worst = {}, [0.0, '']

            @settings(max_examples=1500, deadline=None,
                      suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
            @given(st.data())
            def feed(data):
                node, sub = data.draw(st.sampled_from(subs))
                msg = data.draw(hostile_message(sub.msg_type, sub.raw))
                start = time.perf_counter()
                sub.callback(msg)       # the node's guarded callback, as the executor calls it
                took = time.perf_counter() - start
                if took > worst[0]:
                    worst[:] = [took, f'{type(node).__name__} {sub.topic_name}']
                fed[(type(node).__name__, sub.topic_name)] = fed.get(
                    (type(node).__name__, sub.topic_name), 0) + 1
            feed()
            # Then 1,000 distinct names and tags on every subscriber: what is kept by them
            # (a stranger's choice) must stay bounded.
            for node, sub in subs:
                for i in range(1000):
                    name = f'stranger{i}'
                    msg = {Float64MultiArray: lambda: _array(f'gains episode={i} seq={i + 1}',
                                                             [1.0, 2.0], 2),
                           JointState: lambda: _joint_state(name, [0.0] * 13, [name]),
                           DiagnosticArray: lambda: DiagnosticArray(status=[
                               _diagnostics(name, [name])]),
                           DiagnosticStatus: lambda: _diagnostics(name, [name])}.get(
                               sub.msg_type, sub.msg_type)()
                    sub.callback(serialize_message(msg) if sub.raw else msg)
        finally:
            for node in nodes:
                node.destroy_node()
    assert set(fed) == topics, 'every subscriber was fed'
    for node in nodes:
        errors = getattr(node, 'callback_errors', 0)
        assert errors == 0, f'{type(node).__name__}: {node.last_callback_error}'
        grown = {name: n for name, n in _containers(node) if n > MAX_KEPT}
        assert not grown, f'{type(node).__name__} keeps what strangers send: {grown}'
    controller, learner, simulator, monitor = nodes
    assert controller.draws == 0 and controller.gate.last_seq == 0     # nothing taken
    assert learner.steps == 0 and not learner.writer.held and not learner.operator.frozen
    assert simulator.held is False and simulator.applied_episode == -1
    assert worst[0] < 1.0, f'{worst[1]} took {worst[0]:.2f} s for one message'
