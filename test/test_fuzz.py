"""Fuzzing (hypothesis, derandomised): configuration files and every message a node takes."""

import functools

from hypothesis import given, settings, strategies as st
import numpy as np
from pnac_ros.config.params import load_parameters, PARAMETERS
from pnac_ros.config.regions import ConfigError, load_safe_region, parse_safe_region
from pnac_ros.core import Actor
from pnac_ros.wire import messages
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
import yaml

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)
names = st.sampled_from(['kp', 'kd', 'x', ''])


@st.composite
def region_documents(draw):
    """Mostly well-formed safe-region documents with random damage."""
    constraint = st.one_of(
        st.fixed_dictionaries({'bounds': names}, optional={'lower': scalars, 'upper': scalars}),
        st.fixed_dictionaries({'l1_pair': st.lists(names, max_size=3), 'limit': scalars}),
        st.fixed_dictionaries({'row': st.dictionaries(names, scalars, max_size=3)},
                              optional={'upper': scalars}), values)
    body = draw(st.fixed_dictionaries(
        {'gains': st.one_of(st.just(['kp', 'kd']), values),
         'constraints': st.one_of(st.lists(constraint, max_size=5), values)},
        optional={'initial_gains': st.one_of(st.dictionaries(names, scalars), values)}))
    return draw(st.one_of(st.just({'safe_region': body}), values))


@settings(max_examples=400)
@given(region_documents())
def test_the_region_loader_accepts_or_names_the_problem(doc):
    try:
        region, theta0 = parse_safe_region(doc, 'fuzz.yaml')
    except ConfigError as exc:
        assert 'fuzz.yaml' in str(exc)
        return
    assert np.all(np.isfinite(region.A)) and np.all(np.isfinite(region.b))
    if theta0 is not None:
        assert region.contains(theta0)


@settings(max_examples=300)
@given(st.dictionaries(st.sampled_from(sorted(PARAMETERS) + ['typo']), values, max_size=6))
def test_the_parameter_loader_accepts_or_names_the_problem(tmp_path_factory, learner):
    path = tmp_path_factory.mktemp('fuzz') / 'p.yaml'
    path.write_text(yaml.safe_dump({'learner': {'ros__parameters': learner}}))
    try:
        p = load_parameters(path)
    except ConfigError as exc:
        assert 'p.yaml' in str(exc) or 'command line' in str(exc)
        return
    for key, value in learner.items():
        assert PARAMETERS[key].check(key, p[key], 'again') == p[key]


def test_region_files_that_do_not_fit_the_task_are_errors(tmp_path):
    wrong = tmp_path / 'three.yaml'
    wrong.write_text('safe_region:\n  gains: [a, b, c]\n  constraints:\n'
                     '    - {bounds: a, lower: 0, upper: 1}\n    - {bounds: b, lower: 0, '
                     'upper: 1}\n    - {bounds: c, lower: 0, upper: 1}\n'
                     '  initial_gains: {a: 0.5, b: 0.5, c: 0.5}\n')
    from pnac_ros.config.run_config import load_region
    p = load_parameters('ubot.yaml', overrides={'safe_region_file': str(wrong)})
    with pytest.raises(ConfigError, match=r'three.yaml: gains \[.a., .b., .c.\] do not match'):
        load_region(p)
    with pytest.raises(ConfigError, match='no_such.yaml: no such file'):
        load_safe_region('no_such.yaml')


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300)
@given(st.lists(st.text(max_size=10), max_size=20), st.lists(floats, max_size=25))
def test_step_decoding_takes_a_record_or_raises_value_error(name, position):
    msg = JointState(name=name, position=position)
    try:
        rec = messages.StepDecoder(1).decode(msg)
    except ValueError:
        return
    assert rec.action.shape == (1,) and len(rec.obs) == len(position) - 8


@pytest.fixture(scope='module')
def arm_controller():
    """Yield a real controller node of the arm (never spun: its gains callback is called)."""
    import os
    from graph_helpers import CONFIG, GraphContext
    from pnac_ros.nodes.controller import ControllerNode
    from rclpy.parameter import Parameter
    with GraphContext(int(os.environ['ROS_DOMAIN_ID']), CONFIG / 'arm.yaml') as context:
        node = ControllerNode(context=context, parameter_overrides=[
            Parameter('max_gains_rate', value=1e6)])         # every example at full speed
        try:
            yield node
        finally:
            node.destroy_node()


@st.composite
def gains_arrays(draw):
    """Any float lists, and arm gains around the initial ones: inside, outside, on the edge."""
    region, theta0 = _arm_region()
    kind = draw(st.sampled_from(['any', 'ray', 'ray', 'ray']))
    if kind == 'any':
        return draw(st.lists(floats, max_size=30))
    d = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=region.n, max_size=region.n)))
    if not np.any(d):
        d[0] = 1.0
    Ad = region.A @ d
    slack = region.b - region.A @ theta0
    t_edge = np.min(slack[Ad > 1e-9] / Ad[Ad > 1e-9]) if np.any(Ad > 1e-9) else 10.0
    scale = draw(st.one_of(st.floats(0.0, 2.0), st.sampled_from([0.5, 1.0, 1.5])))
    values = (theta0 + scale * t_edge * d).tolist()
    if draw(st.booleans()) and draw(st.booleans()):          # sometimes broken besides
        i = draw(st.integers(0, region.n - 1))
        values[i] = draw(st.sampled_from([float('nan'), float('inf'), -float('inf')]))
    return values


def _exactly_inside(A, b, theta):
    """
    Return whether A theta <= b holds in exact rational arithmetic (not the product's check).

    None when a row's exact margin is within round-off of zero: there the product's
    floating-point check may go either way, and both are safe to within that round-off.
    """
    from fractions import Fraction
    inside = True
    for row, limit in zip(A, b):
        exact = Fraction(float(limit)) - sum(
            Fraction(float(a)) * Fraction(float(t)) for a, t in zip(row, theta) if a)
        size = abs(float(limit)) + sum(abs(float(a) * float(t)) for a, t in zip(row, theta))
        if abs(exact) <= 1e-9 * (1.0 + size):
            return None
        inside = inside and exact > 0
    return inside


def test_the_controller_gate_never_accepts_an_unsafe_or_malformed_gain(arm_controller):
    """The controller's gains callback on any array: applied only when finite and inside."""
    region, _ = _arm_region()
    seen = []
    ascii_text = st.text(st.characters(max_codepoint=127), max_size=30)

    @settings(max_examples=300)
    @given(gains_arrays(), st.one_of(ascii_text, ascii_text, st.text(max_size=30)))
    def check(data, label):
        msg = messages.array_message(np.array(data) if data else np.zeros(0), label)
        theta = np.array(msg.data, dtype=float)
        fields = messages.parse_tag(msg)[1]
        assert all(isinstance(v, int) for v in fields.values())
        # Without a key a tag need not keep to the grammar, but must be ASCII (wire.tags).
        ok = len(data) == region.n and all(np.isfinite(v) for v in data) and label.isascii()
        if ok:
            ok = _exactly_inside(region.A, region.b, data)
            if ok is None:                  # on the boundary to within round-off
                return
        before, rejected = arm_controller.theta.copy(), arm_controller.rejected
        arm_controller._on_gains(msg)
        applied = arm_controller.rejected == rejected
        assert applied == ok, (data, arm_controller.last_rejection)
        np.testing.assert_array_equal(arm_controller.theta, theta if ok else before)
        seen.append(ok)
    check()
    # both answers were exercised, not only the rejection of random lists
    counts = (seen.count(True), seen.count(False))
    assert min(counts) >= 50, f'{counts[0]} applied, {counts[1]} rejected'


@pytest.fixture
def keyed_arm_controller(tmp_path):
    """Yield the arm's controller with gains authentication on (a key of its own)."""
    import os
    from graph_helpers import CONFIG, GraphContext
    from pnac_ros.nodes.controller import ControllerNode
    from pnac_ros.wire.gains_auth import create_key_file, GainsKey
    from rclpy.parameter import Parameter
    path = create_key_file(tmp_path / 'gains.key')
    with GraphContext(int(os.environ['ROS_DOMAIN_ID']), CONFIG / 'arm.yaml') as context:
        node = ControllerNode(context=context, parameter_overrides=[
            Parameter('max_gains_rate', value=1e6), Parameter('gains_key_file', value=str(path))])
        try:
            key = node.gate.key             # bound to the run (config.run_binding)
            assert key.binding and key.code('x', []) != GainsKey.from_file(path).code('x', [])
            yield node, key
        finally:
            node.destroy_node()


hostile_text = st.one_of(st.text(max_size=40), st.sampled_from(
    ['seq=\u00b2', 'seq=\u0661', 'mac=' + '\u00e9' * 64, 'mac=' + 'AB' * 32, 'x' * 600, '\x00']))


def test_the_authenticated_gate_applies_only_the_key_holders_new_safe_gains(
        keyed_arm_controller):
    """With a key: any tag, code and values; applied only when signed, new, finite, inside."""
    node, key = keyed_arm_controller
    region, seq, seen = _arm_region()[0], [0], []

    @settings(max_examples=300)
    @given(gains_arrays(),
           st.sampled_from(['signed', 'signed', 'replayed', 'tampered', 'hostile']), hostile_text)
    def check(data, how, text):
        seq[0] += 1
        head = f'gains episode=1 seq={seq[0]}'
        label = key.sign(head, data) if how != 'hostile' else f'{head} {text}'
        if how == 'replayed':
            label = key.sign(f'gains episode=1 seq={node.gate.last_seq}', data)
        elif how == 'tampered':
            label = label[:-1] + text[:1] if text else label[:-1]
        ok = how == 'signed' and len(data) == region.n and all(np.isfinite(v) for v in data)
        if ok:
            ok = _exactly_inside(region.A, region.b, data)
            if ok is None:
                return
        if how == 'tampered' and key.verify(label, data):
            return                  # the tampering left the code valid (text[:1] == last)
        # the message applied now, once more: taken as it is (nothing changes, not foreign)
        again = how == 'replayed' and label.endswith(f'mac={node.gate.last_code}')
        before, rejected, foreign = node.theta.copy(), node.rejected, node.foreign
        node._on_gains(messages.array_message(np.array(data) if data else np.zeros(0), label))
        applied = node.rejected == rejected
        assert applied == (ok or again), (how, label, node.last_rejection)
        if again:
            np.testing.assert_array_equal(node.theta, before)
        elif how in ('replayed', 'tampered', 'hostile') or len(data) != region.n:
            assert node.foreign == foreign + 1, (how, node.last_rejection)
        if not applied:
            np.testing.assert_array_equal(node.theta, before)
        seen.append((how, ok))
    check()
    assert sum(ok for _, ok in seen) >= 30, 'too few signed safe gains were exercised'
    assert {how for how, _ in seen} == {'signed', 'replayed', 'tampered', 'hostile'}


@functools.lru_cache(maxsize=None)
def _arm_region():
    return load_safe_region('arm_safe_region.yaml')


def test_an_overflowing_natural_gradient_keeps_the_safe_gains():
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    actor = Actor(2, 'pnac', alpha=0.3, A=region.A, b=region.b, normalise='fisher')
    step = actor.step(theta0, np.array([1e200, -1e200]), np.eye(2) * 1e200)
    assert step.status == 'step_not_finite' and step.kept
    assert step.theta.tolist() == theta0.tolist() and step.feasible


def test_float64_arrays_round_trip_the_tag():
    msg = messages.array_message([1.0], messages.tag('gains', episode=3, resumed=1))
    assert messages.parse_tag(msg) == ('gains', {'episode': 3, 'resumed': 1})
    assert isinstance(msg, Float64MultiArray)
