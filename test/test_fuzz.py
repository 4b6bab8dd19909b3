"""Fuzzing (hypothesis, derandomised): configuration files and every message a node takes."""

import functools

from hypothesis import given, settings, strategies as st
import numpy as np
from pnac_ros.core import Actor
from pnac_ros.nodes import messages
from pnac_ros.params import load_parameters, PARAMETERS
from pnac_ros.regions import ConfigError, load_safe_region, parse_safe_region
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
    from pnac_ros.nodes.controller import load_region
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


@settings(max_examples=300)
@given(st.lists(floats, max_size=30), st.text(max_size=30))
def test_the_controller_gate_never_accepts_an_unsafe_or_malformed_gain(data, label):
    """The gate's reason() on any array: None only for finite in-region gains."""
    region, gate = _arm_gate()
    msg = messages.array_message(np.array(data) if data else np.zeros(0), label)
    theta = np.array(msg.data, dtype=float)
    fields = messages.parse_tag(msg)[1]
    assert all(isinstance(v, int) for v in fields.values())
    ok = theta.shape == (region.n,) and np.all(np.isfinite(theta)) and region.contains(theta)
    assert (gate.reason(theta) is None) == bool(ok)


@functools.lru_cache(maxsize=None)
def _arm_gate():
    from pnac_ros.nodes.controller import load_region
    spec, region, _ = load_region(load_parameters('arm.yaml'))
    return region, _Gate(region, spec)


class _Gate:
    """ControllerNode._reason without a node (the same function, bound to a stand-in)."""

    def __init__(self, region, spec):
        from pnac_ros.core import GaussianLinearPolicy
        from pnac_ros.nodes.controller import ControllerNode
        self.region, self.p = region, {'gate': True, 'max_gains_rate': 1e9}
        self.policy = GaussianLinearPolicy(spec.n_actions, spec.n_features, 0.1)
        self.gain_times = __import__('collections').deque()
        self._rate_exceeded = lambda: ControllerNode._rate_exceeded(self)
        self.reason = lambda theta: ControllerNode._reason(self, theta)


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
